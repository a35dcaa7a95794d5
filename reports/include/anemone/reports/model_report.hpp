#pragma once
// The report of one model (or seed ensemble) on one mission, from the model's evaluation and its
// traces: what `anemone eval` measures, as tables and the paper's figures.
//
// Contents: per horizon the metrics table of the model beside its baselines (RMSE, NRMSE, fit %,
// max |e| per output; outputs where a naive baseline wins marked); the control inputs over time;
// vehicle and model outputs over time (simulation mode, the paper's figures 5 to 10); their
// difference; the residual tests (auto-correlation of the residual and its cross-correlation
// with each input, with the 99 % band) when the evaluation has them; provenance.
//
// Threading: pure function. Errors: anemone::Error on inconsistent shapes.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "anemone/analysis/evaluation.hpp"
#include "anemone/analysis/model_file.hpp"
#include "anemone/analysis/pipeline.hpp"
#include "anemone/reports/document.hpp"

namespace anemone::logger {
class MissionStore;
}

namespace anemone::reports {

// One test segment as drawn: time axis and the three signals, row k at time_s[k].
struct SegmentTrace {
  std::vector<double> time_s;  // seconds from the mission's start
  Eigen::MatrixXd inputs;      // samples x inputs, physical units
  Eigen::MatrixXd measured;    // samples x outputs
  Eigen::MatrixXd model;       // samples x outputs: the model's free-run (simulation) output
};

struct InputInfo {
  std::string name;  // "tau_x"
  std::string unit;  // "N"
};

struct ModelReportInput {
  std::string title;    // e.g. "Model depth-p2q1 on approach-2"
  std::string model;    // the model's name or file
  std::string mission;  // the mission it is evaluated on
  std::vector<InputInfo> inputs;
  std::vector<analysis::OutputChannel> outputs;         // with units and angle flags
  std::vector<analysis::EvaluationReport> evaluations;  // one per horizon, in column order
  std::vector<SegmentTrace> segments;
  std::vector<std::string> notes;  // printed in the summary (e.g. "trained on this mission")
  Provenance provenance;
};

Document build_model_report(const ModelReportInput& input);

// What `anemone report --model` asks for.
struct ModelReportRequest {
  std::vector<std::string> models;  // model files: one, or the members of a seed ensemble
  std::string mission;
  std::vector<double> horizons_s = {analysis::kInfiniteHorizon};  // seconds; inf allowed
  std::optional<double> warmup_s;  // default: analysis::default_warmup_s(rate), as `eval`
  analysis::Predictor predictor = analysis::Predictor::Anchor;  // as eval --predictor
  double past_s = 0.0;                                          // as eval --past
  Provenance provenance;  // database, program, date, command: the caller's; the
                          // mission's dataset hash is added here
};

// The report input of `request` from the mission store, with the calls `anemone eval` makes
// (analysis/pipeline.hpp): the models are loaded (an ensemble's dataset settings must agree),
// the mission synchronized with the first model's settings, the models simulated (an ensemble
// reports the mean of its members' outputs) and evaluated at each horizon beside the first
// model's baselines. Nothing is trained. A model trained on this very mission (and none of it
// held out) gets a note that these are training-data figures.
// Errors: anemone::Error naming the model file, the mission or the setting at fault.
ModelReportInput load_model_report(logger::MissionStore& store, const ModelReportRequest& request);

// The part of load_model_report that needs no store: `models` (one, or an ensemble reported by
// the mean of its members' outputs) simulated on `data` and evaluated at each horizon beside the
// first model's baselines, residual tests included, with the traces of every segment. Title,
// model and mission names, notes and provenance are left to the caller (the sweep report uses
// it for its best configuration on a fold's held-out data).
ModelReportInput model_report_input(const std::vector<analysis::ModelFile>& models,
                                    const analysis::SequenceSet& data,
                                    const std::vector<double>& horizons_s,
                                    std::optional<double> warmup_s,
                                    analysis::Predictor predictor = analysis::Predictor::Anchor,
                                    double past_s = 0.0);

}  // namespace anemone::reports
