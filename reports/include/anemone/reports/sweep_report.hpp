#pragma once
// The comparative report of an architecture sweep, built from plain data: the sweep store (or
// anything else) fills a SweepReportInput; build_sweep_report() turns it into a Document that
// the writers of writers.hpp write as HTML, PDF, Markdown, LaTeX and CSV.
//
// What the report contains (docs/reports.md has the formulas):
//   1. the ranked architecture table: one row per configuration with its parameter count, for
//      each horizon and output the mean ± std over folds and seeds of fit % and RMSE, the mean
//      training time, and the rank (by SweepReportOptions::rank_metric at rank_horizon, averaged
//      over outputs); the baselines as rows below; the best value of each column in bold;
//      configurations beaten by a naive baseline (hold, training_mean) marked with a dagger;
//      beside the per-seed mean of the rank score, the seed ensemble's (EnsembleResult);
//   2. the Wilcoxon signed-rank test of the best configuration against each other one, paired
//      over (fold, seed), with Holm-adjusted p-values and the method used;
//   3. heatmaps of the ranking score over P x Q, one per hidden size;
//   4. accuracy against parameter count with the Pareto front;
//   5. learning curves of the best configurations;
//   6. per-mission sweeps: the transfer table;
//   7. the best configuration on held-out data: the model report's accuracy table, figures and
//      residual tests (SweepReportInput::best_model);
//   8. provenance.
//
// Threading: pure function. Errors: anemone::Error when the input is inconsistent (a trial
// without a metric of a listed horizon or output, an unknown rank horizon or metric).

#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "anemone/reports/document.hpp"
#include "anemone/reports/model_report.hpp"
#include "anemone/schema/database.hpp"

namespace anemone::reports {

// The accuracy of one output channel under one horizon (analysis::ChannelMetrics' fields that
// reports print). Units: rmse and max_abs in the channel's unit, nrmse dimensionless, fit_pct in %.
struct OutputScore {
  double rmse = 0.0;
  double nrmse = 0.0;
  double fit_pct = 0.0;
  double max_abs = 0.0;
};

// metrics[horizon][output]: horizon as the sweep spec writes it ("2", "5", "inf"), output by
// channel name ("depth").
using HorizonScores = std::map<std::string, std::map<std::string, OutputScore>>;

// The training history of one trial; the vectors have equal length (validation may be empty).
struct LearningCurve {
  std::vector<double> epoch;
  std::vector<double> training_loss;
  std::vector<double> validation_loss;
};

// One (configuration, fold, seed) of the sweep.
struct TrialResult {
  std::string configuration;                   // label, e.g. "P=2 Q=1 hidden=8"
  std::map<std::string, std::string> options;  // the configuration's options, e.g. {"p","2"}
  int fold = 0;
  std::int64_t seed = 0;
  std::int64_t parameters = 0;  // trainable parameter count
  double training_s = 0.0;      // wall-clock training time
  HorizonScores metrics;
  LearningCurve curve;
};

// A baseline scored on one fold's test data, under the same protocol.
struct BaselineResult {
  std::string name;  // "hold", "training_mean", "arx"
  int fold = 0;
  HorizonScores metrics;
};

// The seed ensemble of one configuration on one fold: the mean output of its seeds' stored
// models scored on the fold's held-out data (sweeps::seed_ensemble_scores).
struct EnsembleResult {
  std::string configuration;  // TrialResult::configuration's label
  int fold = 0;
  int members = 0;  // seeds averaged
  HorizonScores metrics;
};

// One row of a per-mission sweep's transfer table (sweeps::transfer_table): the best
// configuration of the mission `trained_on` and its rank value on every mission.
struct TransferResult {
  std::string trained_on;
  std::string configuration;
  std::map<std::string, double> scores;  // mission -> the rank metric at the rank horizon
};

struct OutputInfo {
  std::string name;  // "depth"
  std::string unit;  // "m"
};

struct SweepReportInput {
  std::string title;                  // e.g. "Sweep 3: small.toml on pool-1, pool-2"
  std::vector<OutputInfo> outputs;    // in column order
  std::vector<std::string> horizons;  // in column order ("5", "inf")
  std::vector<TrialResult> trials;
  std::vector<BaselineResult> baselines;
  std::vector<EnsembleResult> ensembles;       // empty: no ensemble column
  std::vector<std::string> transfer_missions;  // per-mission sweeps: the transfer table's columns
  std::vector<TransferResult> transfer;        // empty: no transfer table
  // The best configuration's model (its seed ensemble) on one fold's held-out data: the
  // paper's figures (inputs, vehicle and model outputs, their difference) and the residual tests,
  // as the model report draws them (model_report.hpp). Left out when not set.
  std::optional<ModelReportInput> best_model;
  Provenance provenance;
};

struct SweepReportOptions {
  std::string rank_horizon;             // "" = the first of SweepReportInput::horizons
  std::string rank_metric = "fit_pct";  // "fit_pct" (higher better) or "rmse", "nrmse",
                                        // "max_abs" (lower better); averaged over outputs
  // Option names that carry the IIR orders and the hidden size, for the heatmaps. A trial
  // without them is left out of the heatmaps (and said so).
  std::string p_option = "p";
  std::string q_option = "q";
  std::string hidden_option = "hidden";
  int learning_curves = 3;  // the best configurations whose mean learning curves are drawn
};

// The configuration-level summary the tables and figures are drawn from (exposed for tests and
// for callers that print it their own way). Rows sorted by rank, best first.
struct ConfigurationSummary {
  std::string configuration;
  std::map<std::string, std::string> options;
  std::int64_t parameters = 0;
  std::int64_t trials = 0;
  double mean_training_s = 0.0;
  double score = 0.0;  // mean over trials of the rank metric averaged over outputs
  // 1 = best; equal scores share a rank ("1, 2, 2, 4"); 0 = unranked (a score that is not a
  // number), listed last: sweeps::rank (sweeps/rank.hpp), the ranking `sweep results` prints.
  int rank = 0;
  bool beaten_by_naive = false;  // a naive baseline is better on some output and horizon
  // The seed ensembles' rank score, mean and std over folds (NaN without ensembles).
  double ensemble_score = std::numeric_limits<double>::quiet_NaN();
  double ensemble_std = std::numeric_limits<double>::quiet_NaN();
  int ensemble_folds = 0;
  int ensemble_members = 0;  // the most seeds averaged in one fold
};
std::vector<ConfigurationSummary> summarize_configurations(const SweepReportInput& input,
                                                           const SweepReportOptions& options = {});

Document build_sweep_report(const SweepReportInput& input, const SweepReportOptions& options = {});

// The report input of a sweep, read from its trial store (sweeps/store.hpp) alone: every done
// trial with its configuration (the grid's options), fold, seed, parameters, training time,
// metrics at every horizon and learning curve; per fold the baselines; the options ranking as
// the spec's rank_by says and the heatmaps over P x Q per hidden size. `sweep_id` empty: the
// latest sweep. `provenance` is completed with the sweep id, its spec and dataset hashes.
// Errors: anemone::Error naming the database when the sweep is missing or has no done trial.
struct SweepReportRequest {
  std::string sweep_id;
  Provenance provenance;
};
struct LoadedSweepReport {
  SweepReportInput input;
  SweepReportOptions options;
  // Trials pending or running: a sweep still running (or stopped) is reported from its done
  // trials, its title saying "unfinished".
  std::int64_t trials_left = 0;
};
LoadedSweepReport load_sweep_report(schema::Database& db, const SweepReportRequest& request);

}  // namespace anemone::reports
