#pragma once
// The batch trainer (the default): the exact gradient of the simulation-error loss by
// backpropagation through time (DynamicNetwork::loss_and_gradient), Adam or L-BFGS, over
// windows of the training sequences, parallel over windows and deterministic.
//
// Data: sequences of normalized inputs and outputs (one per dataset segment, never joined).
// Validation: the last `val_fraction` of the samples, counted over the sequences in order, so
// it is the END of the training data (the tail of the last segment(s)); the rest is cut into
// windows of `window` samples, consecutive windows overlapping by `warmup` samples so that
// every sample after a sequence's first `warmup` is in the loss exactly once. Windows start
// from a zero filter state; their first `warmup` samples run the filters but are not counted.
// With `horizon` H > 0 the loss is the anchored-window loss (LossSpec) from each window's
// start, the objective `eval --horizon` measures.
//
// Loss reported and minimized: the mean squared error on the normalized outputs over the counted
// samples and output channels, sum ||y - y_d||^2 / (N n_y) (anchored when H > 0).
//
// Determinism: every random choice (initialization, window order) draws from one Random seeded
// with `seed`. Per-window gradients are computed in parallel into one slot per window and then
// summed in window order, so the result does not depend on `threads`: the same seed gives the
// same parameters bit for bit with 1 or N threads, on the same build.
//
// Resume: TrainerState holds everything the loop needs (current and best parameters, optimizer
// state, generator state, epoch, learning curve); train_batch() on a restored state continues
// exactly where it stopped, so an interrupted and resumed run equals an uninterrupted one.
//
// Threading: train_batch() blocks; it runs `threads` worker threads and calls the callback on
// the calling thread. The network must not be used elsewhere meanwhile.

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "anemone/analysis/eigen.hpp"
#include "anemone/analysis/network.hpp"
#include "anemone/analysis/optimizers.hpp"

namespace anemone::analysis {

// One training sequence (a dataset segment), normalized. inputs: T x n_u, outputs: T x n_y.
struct Sequence {
  Matrix inputs;
  Matrix outputs;
};

enum class OptimizerKind { Adam, Lbfgs };
std::string_view to_string(OptimizerKind kind);
OptimizerKind parse_optimizer(std::string_view text);  // "adam" | "lbfgs"; Error otherwise

// How a new training run starts (docs/engine.md, Initialization).
//   Random: every parameter drawn from the seed (InitOptions).
//   Linear: the network needs the bypass stack linear_bypass() builds (linear_init.hpp). The
//           best linear model of the training parts (ARX by AIC on the normalized data, then
//           refined on the training loss by L-BFGS: an output-error fit) goes into the bypass;
//           the main stack is drawn from the seed and its output layer zeroed, so that before
//           the first step the network's output is the linear model's. The starting point is
//           epoch 0 of the learning curve: training keeps it unless an epoch beats it.
enum class InitKind { Random, Linear };
std::string_view to_string(InitKind kind);
InitKind parse_init_kind(std::string_view text);  // "random" | "linear"; Error otherwise

// The filter state each training window, validation part and evaluated segment starts from
// (docs/engine.md, Initial state).
//   Zero:     every filter starts at zero (the paper).
//   Observer: the network's linear stack (linear_init.hpp) runs as an observer over the warm-up:
//             at each warm-up sample its output is corrected to the measured one, so that after
//             the warm-up its state is what the measured outputs imply (for the linear start,
//             exactly the ARX model's initial conditions); the loss and the metrics count only
//             samples after the warm-up, which run free.
enum class InitialState { Zero, Observer };
std::string_view to_string(InitialState kind);
InitialState parse_initial_state(std::string_view text);  // "zero" | "observer"

// The folds of TrainOptions::kCvAuto (chosen on the SISO systems, bench/RESULTS.md).
inline constexpr int kAutoCvFolds = 3;
// With several sequences, auto's folds are whole sequences, at most this many.
inline constexpr int kMaxSequenceFolds = 5;

struct TrainOptions {
  int epochs = 300;  // passes over the training windows
  // Budgets in optimizer steps (Adam: one per batch of windows; L-BFGS: one per iteration),
  // so that short data gets as much training as long data: the run lasts at least
  // ceil(min_steps / steps per epoch) epochs and waits at least ceil(patience_steps / steps per
  // epoch) epochs for an improvement (0: epochs and patience alone). train's `--epochs auto`
  // and `--patience auto` (docs/engine.md, "Training budget").
  Index min_steps = 0;
  Index patience_steps = 0;
  // A cap in optimizer steps (0: none): the run lasts at most ceil(max_steps / steps per epoch)
  // epochs (at least one), whatever epochs and min_steps say, so that a recipe sized for short
  // data stays affordable on long data (train's `--max-steps`, the deep recipe).
  Index max_steps = 0;
  // Starts trained (docs/engine.md, "Restarts"): the configured start (init_kind) and
  // restarts - 1 random draws (seeds restart_seed(seed, k)); the parameters with the lowest
  // validation loss over all of them are kept. 1: the configured start alone.
  int restarts = 1;
  OptimizerKind optimizer = OptimizerKind::Adam;
  double lr = 0.005;        // Adam step size (L-BFGS: unused, see LbfgsOptions)
  Index window = 1000;      // samples per training window
  Index warmup = 50;        // samples per window excluded from the loss
  Index batch_windows = 8;  // windows per Adam step (0: all); L-BFGS: all
  double clip_norm = 10.0;  // gradient norm clip for Adam (0: off)
  // Decoupled weight decay (AdamW): after each Adam step the input weights W of every layer
  // (not the linear bypass, the biases, the numerators, the poles or the slopes) are multiplied
  // by 1 - lr * weight_decay, pulling the layers' couplings toward zero (docs/engine.md, "Weight
  // decay"; measured, not in any recipe). L-BFGS steps ignore it. 0: off.
  double weight_decay = 0.0;
  double val_fraction = 0.2;  // tail of the data for validation (0: none)
  // The validation samples as val_blocks equal blocks spread over the data (counted over the
  // sequences in order), the last one at the end; 1: the tail alone. The training parts are
  // what lies between them (docs/engine.md, Batch trainer).
  Index val_blocks = 1;
  // The validation samples as fold val_fold of val_folds equal consecutive blocks of the data
  // (counted over the sequences in order), overriding val_fraction and val_blocks; 0: off. What
  // cv_folds trains each fold with.
  Index val_folds = 0;
  Index val_fold = 0;
  // The number of epochs chosen by cross-validation on the training data (docs/engine.md,
  // "Cross-validated stopping"): the network is trained cv_folds times, each time with one of
  // cv_folds blocks as validation (val_folds), up to the budget above (epochs, min_steps, and
  // patience, patience_steps on each fold); the epoch count whose validation loss relative to the
  // fold's start is lowest on average over the folds (0: the start itself) is then trained on
  // all the data, without validation. 0: off (the validation tail judges each epoch).
  // kCvAuto: kAutoCvFolds folds when every epoch is one Adam step (the training windows of the
  // usual split fit in one batch) and the start is the linear start drawn here (not a warm
  // start, whose promise is to end no worse than it on the validation tail); else off.
  static constexpr int kCvAuto = -1;
  int cv_folds = 0;
  int patience = 40;  // epochs without improvement before stopping (0: off)
  std::uint64_t seed = 1;
  int threads = 1;          // worker threads (0: hardware concurrency)
  Index horizon = 0;        // anchored-window loss horizon in samples (0: none)
  Index anchor_stride = 1;  // with a horizon: a window from every s-th sample (LossSpec); 0: the
                            // consecutive windows of eval only (one anchor phase)
  bool initialize = true;   // draw initial parameters from the seed; false:
                            // start from the network's current parameters (a warm
                            // start, itself the epoch-0 candidate for the best epoch)
  InitOptions init;
  InitKind init_kind = InitKind::Random;
  int linear_epochs = 200;  // Linear: L-BFGS iterations of the output-error refinement (0: ARX)
  // Linear: the main stack's dynamic neurons start with the linear model's dominant poles
  // (seed_layer_poles(), linear_init.hpp) instead of their random draw.
  bool linear_poles = false;
  // Cross-validated stopping's folds are whole sequences when there are at least 2 (set when
  // cv_folds = kCvAuto is resolved; transient like val_sequences).
  bool cv_by_sequence = false;
  // Linear: the outputs (indices, increasing) that start from the random draw instead: their
  // linear path silent (release_outputs(), linear_init.hpp), their layer output weights drawn
  // (`train --linear-outputs`). Empty: every output gets the linear start.
  std::vector<int> random_outputs;
  // The validation samples as these whole sequences (indices into the data; the rest trains),
  // overriding val_folds, val_fraction and val_blocks. Set by cross-validated stopping for its
  // folds of whole sequences, never stored in a checkpoint (the folds are not checkpointed).
  std::vector<int> val_sequences;
  InitialState initial_state = InitialState::Zero;  // Observer needs a linear stack
  AdamOptions adam;                                 // lr above overrides adam.lr
  LbfgsOptions lbfgs;

  // Throws anemone::Error naming the first invalid option and the accepted range.
  void validate() const;
  // The loss the trainer minimizes (and validates with).
  LossSpec loss() const { return {warmup, horizon, horizon > 0 ? anchor_stride : 0}; }
};

struct LearningCurve {
  std::vector<double> train;  // training loss per epoch
  std::vector<double> val;    // validation loss per epoch (NaN entries when there is none)
};

enum class TrainStatus {
  Completed,         // ran all epochs
  EarlyStopped,      // patience exhausted
  Interrupted,       // the callback asked to stop
  NonFinite,         // the loss or gradient became non-finite (diverged); best model kept
  LineSearchFailed,  // L-BFGS could not decrease the loss (converged to numerical precision)
  NoData             // nothing to train on (no window longer than the warm-up)
};
std::string_view to_string(TrainStatus status);

struct TrainSummary {
  TrainStatus status = TrainStatus::Completed;
  std::string message;  // one sentence for the user
  int epochs_run = 0;   // total completed epochs (including those before a resume)
  int best_epoch = 0;   // epoch (1-based) whose parameters the network now holds (0: a start)
  int best_start = 0;   // the start they came from: 0 the configured one, k random start k
  std::vector<double> start_losses;  // restarts > 1: the best validation loss of each start
                                     // (index k), as far as they ran
  double final_train_loss = std::numeric_limits<double>::quiet_NaN();
  double final_val_loss = std::numeric_limits<double>::quiet_NaN();
  double best_loss = std::numeric_limits<double>::quiet_NaN();   // validation loss (train loss
                                                                 // when there is no validation)
  double start_loss = std::numeric_limits<double>::quiet_NaN();  // the configured start's (a
                                                                 // linear or given start)
  // cv_folds > 0: the epoch count the folds chose and each fold's validation loss per epoch
  // (index 0: the start), as far as the fold ran.
  int cv_epochs = -1;
  std::vector<std::vector<double>> cv_curves;
  LearningCurve curve;
  double seconds = 0.0;     // wall time of all epochs, including before a resume
  Index train_samples = 0;  // counted in the training loss
  Index val_samples = 0;    // counted in the validation loss
  Index windows = 0;
};

// Everything needed to continue a run (checkpointed by checkpoint.hpp).
struct TrainerState {
  std::int64_t epoch = 0;  // completed epochs
  Vector parameters;       // current parameters (empty: not started)
  Vector best_parameters;
  double best_loss = std::numeric_limits<double>::infinity();
  std::int64_t best_epoch = 0;
  std::int64_t best_start = 0;       // TrainSummary::best_start of best_parameters
  std::vector<double> start_losses;  // TrainSummary::start_losses of the random starts
  std::string random_state;          // Random::state()
  AdamState adam;
  LbfgsState lbfgs;
  LearningCurve curve;
  double seconds = 0.0;

  bool started() const { return parameters.size() > 0; }
};

struct EpochReport {
  int epoch = 0;   // 1-based, just completed
  int epochs = 0;  // planned
  int start = 0;   // the start being trained (TrainOptions::restarts): 0 the configured one,
                   // k >= 1 random start k, trained before it
  int starts = 1;  // TrainOptions::restarts
  int fold = 0;    // TrainOptions::cv_folds: the fold being trained (1-based), 0 the final run
  int folds = 0;   // TrainOptions::cv_folds
  double train_loss = 0.0;
  double val_loss = std::numeric_limits<double>::quiet_NaN();
  bool improved = false;
  double seconds = 0.0;  // wall time of this epoch
};

// Called after every epoch on the calling thread with the state as it is (suitable for a
// checkpoint). Return false to stop (status Interrupted).
using EpochCallback = std::function<bool(const EpochReport&, const TrainerState&)>;

// Trains `network` on `data`. `state` is in/out: a default TrainerState starts a new run
// (parameters drawn from options.seed unless !options.initialize); a state returned by an
// earlier call (or loaded from a checkpoint) continues it. On return the network holds the
// best parameters seen (by validation loss when there is validation) and `state` holds the
// current ones. Errors: anemone::Error for invalid options or data shapes.
TrainSummary train_batch(DynamicNetwork& network, const std::vector<Sequence>& data,
                         const TrainOptions& options, TrainerState& state,
                         const EpochCallback& on_epoch = {});

// Multiplies the input weights W of every layer of `network` (not its linear bypass) within the
// parameter vector `x` by `factor`, leaving every other parameter as it is: the weight decay
// step of TrainOptions::weight_decay (factor 1 - lr * weight_decay).
void decay_layer_weights(const DynamicNetwork& network, VectorRef x, double factor);

// The seed of random start k >= 1 of a run seeded with `seed` (TrainOptions::restarts): a mix,
// so that the starts of runs with neighbouring seeds (train --seeds 1-16) differ.
std::uint64_t restart_seed(std::uint64_t seed, int k);

// The training/validation split and windows train_batch() uses (exposed for tests and the CLI).
struct TrainingWindow {
  int sequence = 0;  // index into the training part list
  Index start = 0;
  Index length = 0;
};
struct DataSplit {
  std::vector<Sequence> train;          // training parts (sequence heads)
  std::vector<Sequence> validation;     // validation parts (sequence tails and whole sequences)
  std::vector<TrainingWindow> windows;  // over `train`
};
DataSplit split_data(const std::vector<Sequence>& data, const TrainOptions& options);
// What TrainOptions::kCvAuto resolves to on `data`: kAutoCvFolds or 0.
int auto_cv_folds(const std::vector<Sequence>& data, const TrainOptions& options);

// Mean squared error (as train_batch reports it) of the network's free run over `sequences`,
// each from a zero state, with `warmup` and `horizon` as in LossSpec. NaN when nothing counts.
double sequence_loss(const DynamicNetwork& network, const std::vector<Sequence>& sequences,
                     Index warmup, Index horizon, int threads = 1);
double sequence_loss(const DynamicNetwork& network, const std::vector<Sequence>& sequences,
                     const LossSpec& loss, int threads = 1,
                     InitialState initial_state = InitialState::Zero);

}  // namespace anemone::analysis
