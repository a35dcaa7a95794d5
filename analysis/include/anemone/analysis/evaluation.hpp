#pragma once
// The evaluation protocol: horizons, windows, additive anchoring, warm-up, baselines beside the
// model, the "loses to a naive baseline" flag, and the report the CLI prints.
//
// Input is the model's FREE-RUN output over each test segment (computed elsewhere: the network
// in simulation mode, or prediction-mode online adaptation), samples x outputs in physical units,
// one matrix per segment, row k at the segment's k-th grid sample. The model's internal state is
// carried through the whole segment, so one free run per segment serves every horizon.
//
// Protocol (docs/evaluation.md has the worked example):
//   horizon inf : one window per segment, the model output reported as it is (no anchoring).
//   horizon H s : h = round(H * rate) samples; windows [0, h), [h, 2h), ... from each segment's
//                 first sample, without overlap; the last, shorter window counts. Within a
//                 window starting at k0 the reported output is
//                     y_rep(k) = y_model(k) - y_model(k0) + y(k0)          (additive anchoring)
//                 for every model, ARX included (so y_rep(k0) = y(k0): a zero error that counts).
//   predictor   : anchor (the default) as above. disturbance (offset-free prediction, as MPC
//                 uses a model): within the window at k0 > 0 the model's error over the past
//                 p = round(past_s * rate) samples, e(j) = y(j) - y_model(j) for
//                 j = max(0, k0 - p) .. k0, is fitted by least squares with a line a + b (j - k0),
//                 and the window is predicted with that rate disturbance b held:
//                     y_rep(k) = y_model(k) - y_model(k0) + y(k0) + b (k - k0)
//                 (b = 0 with fewer than 2 past samples: the first window of a segment).
//                 input-disturbance: a constant c added to every input explains the past instead.
//                 The model is re-simulated (WindowSimulator) from its free-run state at
//                 k0 - 2p with u + c (a lead-in of p samples, so that its state has taken c in),
//                 c minimizes the anchored error over the past j = k0 - p .. k0 in units of the
//                 model's output scales, sum_j,o ((y(j) - y(k0-p)) - (y_c(j) - y_c(k0-p)))^2
//                 / s_o^2 + kInputDisturbanceRidge * p * |c / s_u|^2 (Gauss-Newton, at most
//                 kInputDisturbanceIterations steps, from the previous window's c), and
//                     y_rep(k) = y_c(k) - y_c(k0) + y(k0)
//                 (c = 0 with fewer than 2 past samples). Under either disturbance predictor ARX
//                 is scored as its own k-step predictor from the measured outputs (its recursion
//                 restarted at every window from the measured past), hold as before.
//   warm-up W s : w = round(W * rate) first samples of each segment are excluded from every
//                 metric and residual test; they still belong to windows (and are written to the
//                 predictions CSV with warmup = 1).
// Metrics (metrics.hpp) are pooled over all evaluated samples of all windows and segments.
//
// Errors: invalid options or mismatched shapes throw anemone::Error with what was expected.
// Threading: pure functions.

#include <Eigen/Core>
#include <cstdint>
#include <iosfwd>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/analysis/baselines.hpp"
#include "anemone/analysis/metrics.hpp"

namespace anemone::analysis {

inline constexpr double kInfiniteHorizon = std::numeric_limits<double>::infinity();

// How a window is predicted from the model's free run (the protocol above).
enum class Predictor { Anchor, Disturbance, InputDisturbance };
// "anchor", "disturbance" or "input-disturbance"; Error naming them otherwise.
Predictor parse_predictor(std::string_view text);
std::string to_string(Predictor predictor);
// The input-disturbance fit's ridge per past sample (in squared input scales) and its
// Gauss-Newton steps per window.
inline constexpr double kInputDisturbanceRidge = 1e-3;
inline constexpr int kInputDisturbanceIterations = 4;

struct ProtocolOptions {
  double rate_hz = 0.0;                 // grid rate of the dataset, > 0
  double horizon_s = kInfiniteHorizon;  // > 0; kInfiniteHorizon: whole segments
  double warmup_s = 0.0;                // >= 0; the CLI documents its own default
  Predictor predictor = Predictor::Anchor;
  double past_s = 0.0;  // disturbance: the past fitted, seconds; 0: the horizon
  // Throws anemone::Error when rate_hz <= 0, horizon_s <= 0 or NaN, warmup_s < 0, or the
  // horizon rounds to zero samples.
  void validate() const;
  bool infinite() const { return horizon_s == kInfiniteHorizon; }
  // round(horizon_s * rate_hz); 0 means infinite (one window per segment).
  std::int64_t horizon_samples() const;
  // round(warmup_s * rate_hz).
  std::int64_t warmup_samples() const;
  // The disturbance predictor's past in samples: round(past_s * rate_hz), the horizon's when
  // past_s is 0.
  std::int64_t past_samples() const;
  // Whether windows are predicted with the output-rate disturbance (a finite horizon and that
  // predictor), with the input disturbance, or with either (from the measured past).
  bool disturbance() const { return predictor == Predictor::Disturbance && !infinite(); }
  bool input_disturbance() const { return predictor == Predictor::InputDisturbance && !infinite(); }
  bool from_past() const { return disturbance() || input_disturbance(); }
};

// What the input-disturbance predictor needs of a model: its output re-simulated over part of a
// test segment from the state of its free run, with a constant added to every input.
class WindowSimulator {
 public:
  virtual ~WindowSimulator() = default;
  // The output over samples [begin, end) of test segment `segment` (end - begin rows x outputs,
  // physical units), starting from the state the free run has at `begin`, with `offset` (one
  // entry per input, physical units) added to every input sample. Row 0 is sample `begin`.
  virtual Eigen::MatrixXd simulate(std::size_t segment, std::int64_t begin, std::int64_t end,
                                   const Eigen::RowVectorXd& offset) = 0;
  // The first sample a re-simulation may start from (the end of an observer's warm-up, else 0).
  virtual std::int64_t earliest(std::size_t segment) const = 0;
  // Scales of the inputs and outputs (the model's normalization), for the fit's units.
  virtual Eigen::RowVectorXd input_scale() const = 0;
  virtual Eigen::RowVectorXd output_scale() const = 0;
};

// A window of samples [begin, end) of one segment.
struct HorizonWindow {
  std::int64_t begin = 0;
  std::int64_t end = 0;
  friend bool operator==(const HorizonWindow&, const HorizonWindow&) = default;
};

// Consecutive windows covering [0, samples): horizon_samples = 0 gives one window.
// Example: samples 10, horizon 4 -> [0,4) [4,8) [8,10).
std::vector<HorizonWindow> make_windows(std::int64_t samples, std::int64_t horizon_samples);

// The reported output of one segment: anchored per window (horizon_samples > 0) or the model
// output unchanged (horizon_samples = 0). measured, model: samples x outputs.
Eigen::MatrixXd anchor(const Eigen::MatrixXd& measured, const Eigen::MatrixXd& model,
                       std::int64_t horizon_samples);

// The disturbance predictor's reported output of one segment (see the protocol above), and in
// `rate` (when given) the estimated output-rate disturbance b of each sample's window, per
// sample (units per sample).
Eigen::MatrixXd anchor_with_disturbance(const Eigen::MatrixXd& measured,
                                        const Eigen::MatrixXd& model, std::int64_t horizon_samples,
                                        std::int64_t past_samples, Eigen::MatrixXd* rate = nullptr);

// The input-disturbance predictor's reported output of test segment `segment` (the protocol
// above; `model` is the free run, which the first window and windows with too short a past
// keep), and in `offsets` (when given) each sample's window's estimated input disturbance c,
// samples x inputs in physical units.
Eigen::MatrixXd anchor_with_input_disturbance(
    const Eigen::MatrixXd& measured, const Eigen::MatrixXd& model, std::int64_t horizon_samples,
    std::int64_t past_samples, WindowSimulator& simulator, std::size_t segment,
    const std::vector<bool>& is_angle, Eigen::MatrixXd* offsets = nullptr);

// true for samples that count in metrics: every sample from index warmup_samples on.
SampleMask evaluated_mask(std::int64_t samples, std::int64_t warmup_samples);

// Per-sample result of the protocol, for metrics and for the predictions CSV
// (segment, time_s, warmup = !evaluated, <channel>, <channel>_model = reported).
struct ProtocolOutput {
  std::vector<Eigen::MatrixXd> reported;  // per segment, samples x outputs
  std::vector<SampleMask> evaluated;      // per segment
  // The disturbance predictor: per segment, samples x outputs, each sample's window's estimated
  // output-rate disturbance in units per second (empty for the anchor predictor).
  std::vector<Eigen::MatrixXd> disturbance;
  // The input-disturbance predictor: per segment, samples x inputs, each sample's window's
  // estimated input disturbance in physical units (empty otherwise).
  std::vector<Eigen::MatrixXd> input_disturbance;
  std::int64_t windows = 0;            // total over segments
  std::int64_t evaluated_samples = 0;  // total over segments
};

// Applies the protocol to every segment. anchored = false reports the free run as it is
// whatever the horizon (used for the "training_mean" baseline only). The input-disturbance
// predictor needs `simulator` (the model's) and `is_angle` (per output). Throws anemone::Error
// when segment counts or shapes differ, options are invalid or the simulator is missing.
ProtocolOutput apply_protocol(const std::vector<Eigen::MatrixXd>& measured,
                              const std::vector<Eigen::MatrixXd>& model_free_run,
                              const ProtocolOptions& options, bool anchored = true,
                              WindowSimulator* simulator = nullptr,
                              const std::vector<bool>& is_angle = {});

// Writes the predictions CSV of `eval --export-predictions`: a header
//   segment,time_s,warmup,<name>,<name>_model,...   (one pair per output, in order)
// and with the disturbance predictor a third column per output, <name>_disturbance (the
// window's estimated rate disturbance, units per second), with the input-disturbance predictor
// a column per input after them, <input>_disturbance (physical units; `input_names` then
// required),
// then one row per sample of every segment, warm-up rows included (warmup = 1, excluded from
// metrics), measured and reported values in physical units. segment is segment_ids[s] (the
// dataset's segment index), time_s = logger::grid_time_s(segment_start_s[s], rate_hz, k) (the
// time `export` writes for the same sample). Numbers go through
// anemone::format_double (locale-independent, shortest form that reads back exactly), so the
// metrics can be recomputed from the file bit for bit. Lines end with '\n'.
// Throws anemone::Error when the vector sizes disagree.
void write_predictions_csv(std::ostream& out, const std::vector<std::string>& output_names,
                           const std::vector<std::int64_t>& segment_ids,
                           const std::vector<double>& segment_start_s, double rate_hz,
                           const std::vector<Eigen::MatrixXd>& measured,
                           const ProtocolOutput& protocol,
                           const std::vector<std::string>& input_names = {});

// ---- The full evaluation of one model with its baselines ----

struct OutputChannel {
  std::string name;       // e.g. "depth"
  std::string unit;       // e.g. "m"
  bool is_angle = false;  // degrees; errors wrapped to (-180, 180]
};

struct EvaluationInput {
  std::vector<OutputChannel> outputs;     // one per output column
  std::vector<std::string> input_names;   // one per input column (residual cross-correlation)
  std::vector<Eigen::MatrixXd> inputs;    // per test segment: samples x inputs
  std::vector<Eigen::MatrixXd> measured;  // per test segment: samples x outputs
  std::vector<Eigen::MatrixXd> model;     // per test segment: the model's free-run output
  WindowSimulator* simulator = nullptr;   // the model's, for the input-disturbance predictor
};

struct EvaluationOptions {
  ProtocolOptions protocol;
  bool residual_tests = true;
  int residual_lags = kDefaultResidualLags;  // L
};

struct OutputReport {
  OutputChannel channel;
  ChannelMetrics metrics;
};

struct BaselineReport {
  std::string name;  // "hold", "training_mean", "arx"
  bool anchored = true;
  std::vector<OutputReport> outputs;  // same order as EvaluationInput::outputs
};

struct EvaluationReport {
  double rate_hz = 0.0;
  double horizon_s = kInfiniteHorizon;  // kInfiniteHorizon for pure simulation
  double warmup_s = 0.0;
  Predictor predictor = Predictor::Anchor;
  double past_s = 0.0;               // the disturbance predictor's past in seconds (0 otherwise)
  std::int64_t horizon_samples = 0;  // 0: infinite
  std::int64_t warmup_samples = 0;
  std::int64_t segments = 0;
  std::int64_t windows = 0;
  std::int64_t samples = 0;               // evaluated samples (same for every output)
  std::int64_t total_samples = 0;         // including warm-up
  std::vector<OutputReport> outputs;      // the model
  std::vector<BaselineReport> baselines;  // hold, training_mean (if fitted), arx (if fitted)
  std::vector<ResidualTest> residuals;    // per output (empty when disabled)
  std::vector<std::string> input_names;
  // Per output: the naive baselines ("hold", "training_mean") whose RMSE is strictly lower
  // than the model's; see naive_baselines_beating(). Non-empty means the output is flagged.
  std::vector<std::vector<std::string>> beaten_by;
  std::vector<std::string> arx_orders;  // per output, describe(orders), when ARX ran
};

// Runs the protocol on the model and on every baseline available from `baselines`, computes
// metrics, residual tests and flags. Throws anemone::Error on inconsistent shapes or options.
EvaluationReport evaluate(const EvaluationInput& input, const BaselineModels& baselines,
                          const EvaluationOptions& options);

// Per output, the names of the naive baselines (hold, training_mean; never arx) with a strictly
// lower RMSE than the model's. A model whose RMSE is not finite (diverged) loses to every naive
// baseline with a finite RMSE.
std::vector<std::vector<std::string>> naive_baselines_beating(const EvaluationReport& report);

// The report as one JSON document (nlohmann::json inside the .cpp; the header stays JSON-free):
//   {"horizon_s": number | null (infinite), "warmup_s", "rate_hz", "horizon_samples",
//    "warmup_samples", "segments", "windows", "samples", "total_samples",
//    "outputs":   {channel: {"rmse","nrmse","ratio","fit_pct","max_abs","mean_error",
//                            "samples","unit","beaten_by":[...]}},
//    "baselines": {name: {channel: {same fields, no beaten_by}}},
//    "flags":     {channel: [naive baselines beating the model]}   (only flagged outputs),
//    "arx_orders": {channel: "na=.. nb=.. nk=.."},
//    "residuals": {channel: {"samples","band","auto":{"lags":[..],"values":[..],"outside"},
//                            "cross":{input: {...}}}},
//    "formulas": {"rmse": "...", ...}}
// Non-finite numbers are written as null. `indent` < 0 gives one line.
std::string report_to_json(const EvaluationReport& report, int indent = 2);

}  // namespace anemone::analysis
