#pragma once
// Scores of a sweep computed after the fact from its stored models, never by retraining: the
// seed ensemble of each configuration on each fold's held-out data, and the transfer table of a
// per-mission sweep. `anemone sweep results` and `anemone report` both call these, so the two
// print the same numbers.
//
//   configuration_key      the options of a trial's configuration without its seed: trials of
//                          one configuration have equal keys
//   configuration_label    "P=2 Q=1 hidden=8" from a trial's configuration and the spec's grid
//   rank_value             a trial's (or baseline's) metrics -> the spec's rank_by value,
//                          averaged over outputs
//   rank_configurations    the sweep's configurations ranked by the one rule of rank.hpp
//   seed_ensemble_scores   per (configuration, fold): the mean output of the seeds' models,
//                          evaluated on the fold's test data at every horizon of the spec, as a
//                          trial's eval does
//   transfer_table         per mission of a per_mission sweep: its best configuration scored on
//                          every mission (docs/sweeps.md, Per-mission sweeps)
//
// Threading: the store is used by the calling thread only. Errors: anemone::Error (a stored
// model that does not load, a mission whose dataset is gone).

#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/schema/database.hpp"
#include "anemone/sweeps/folds.hpp"
#include "anemone/sweeps/spec.hpp"
#include "anemone/sweeps/store.hpp"

namespace anemone::sweeps {

// The configuration without its seed: the trials that differ only by seed share it.
nlohmann::json configuration_without_seed(const nlohmann::json& configuration);

// A configuration as a key: option name -> value, the seed left out. A trial's configuration is
// resolved (analysis::resolve_train_options: every option, canonical text), so two spellings of
// one configuration have one key.
using ConfigurationKey = analysis::TrainOptionValues;
ConfigurationKey configuration_key(const nlohmann::json& configuration);

// "P=2 Q=1 hidden=8": the grid's options in the spec's order ("?" for one the configuration
// lacks), "(fixed)" for a sweep without a grid.
std::string configuration_label(const nlohmann::json& configuration,
                                const std::vector<GridAxis>& grid);

// metrics[horizon][channel][metric] (a trial's result["metrics"], one baseline's entry of
// result["baselines"]) -> the rank_by metric at the rank_by horizon averaged over channels; NaN
// when a channel's value is missing or not a number.
double rank_value(const nlohmann::json& metrics, const RankBy& rank);

// One configuration of a sweep with its place in the ranking (rank.hpp: the mean of rank_value
// over its done trials, competition ranking on ties, unranked without a score).
// NOLINTNEXTLINE(bugprone-exception-escape): false positive for any struct with a json member
struct RankedConfiguration {
  ConfigurationKey key;
  nlohmann::json configuration;  // without the seed
  std::string label;             // configuration_label
  int done = 0;
  int failed = 0;
  int parameters = 0;          // of its done trials (0 without one)
  double seconds = 0.0;        // summed over its done trials
  std::vector<double> values;  // rank_value of each done trial, in the order of `trials`
  double score = 0.0;          // the mean of `values`; NaN when unranked
  int rank = 0;                // 1 = best; 0 = unranked
};

// Every configuration with a trial in `trials` (any state), best first; configurations of equal
// score, and the unranked, in the order of their first trial.
std::vector<RankedConfiguration> rank_configurations(const std::vector<TrialRecord>& trials,
                                                     const RankBy& rank_by,
                                                     const std::vector<GridAxis>& grid);

// The seed ensemble of one configuration on one fold.
// NOLINTNEXTLINE(bugprone-exception-escape): false positive for any struct with a json member
struct EnsembleScore {
  nlohmann::json configuration;  // without the seed
  std::string label;             // configuration_label
  int fold = 0;
  int members = 0;  // the done seeds whose models were averaged
  // {horizon: {channel: {rmse, nrmse, fit_pct, max_abs}}}, as a trial's result["metrics"]. An
  // ensemble of one is its model: the trial's stored metrics, nothing simulated.
  nlohmann::json metrics;
};

// Every (configuration, fold) with at least one done trial, in the order of `trials`.
std::vector<EnsembleScore> seed_ensemble_scores(schema::Database& db, TrialStore& store,
                                                const SweepRecord& sweep, const SweepSpec& spec,
                                                const std::vector<TrialRecord>& trials);

// The held-out data of one of the sweep's folds, as its trials were evaluated on (the fold's test
// missions from the sweep's stored datasets, its test exclusions applied).
analysis::SequenceSet fold_test_data(schema::Database& db, const SweepRecord& sweep,
                                     const Fold& fold, const analysis::DatasetSettings& settings);

// One row of the transfer table: the best configuration of the mission `trained_on` (ranked by
// rank_configurations over that mission's done trials) and its rank_by value on every
// mission of the spec: on its own, the cross-validated mean; on each other, the mean over its
// fold models (each trained on k-1 blocks of its mission) evaluated on the whole other mission.
// NOLINTNEXTLINE(bugprone-exception-escape): false positive for any struct with a json member
struct TransferRow {
  std::string trained_on;
  nlohmann::json configuration;  // without the seed
  std::string label;
  std::map<std::string, double> scores;  // mission -> rank_by value
};

// Empty unless spec.per_mission. Rows in the order of spec.missions (missions without a done
// trial left out).
std::vector<TransferRow> transfer_table(schema::Database& db, TrialStore& store,
                                        const SweepRecord& sweep, const SweepSpec& spec,
                                        const std::vector<TrialRecord>& trials);

// For each mission the sweep used (by the name it had then), the mission's name now: the one
// that holds the sweep's dataset of it (`missions rename` keeps a mission's datasets), the name
// itself when it still holds it or no mission does (the dataset deleted: loading it by name
// synchronizes it again).
std::map<std::string, std::string> current_mission_names(schema::Database& db,
                                                         const SweepRecord& sweep);

}  // namespace anemone::sweeps
