#include "anemone/analysis/batch_trainer.hpp"

#include <chrono>
#include <cmath>
#include <functional>
#include <numeric>

#include "anemone/analysis/linear_init.hpp"
#include "anemone/analysis/random.hpp"
#include "anemone/schema/error.hpp"
#include "parallel.hpp"

namespace anemone::analysis {

std::string_view to_string(OptimizerKind kind) {
  return kind == OptimizerKind::Adam ? "adam" : "lbfgs";
}

std::string_view to_string(InitKind kind) { return kind == InitKind::Linear ? "linear" : "random"; }

InitKind parse_init_kind(std::string_view text) {
  if (text == "random") return InitKind::Random;
  if (text == "linear") return InitKind::Linear;
  throw Error("unknown initialization '" + std::string(text) + "' (expected linear or random)");
}

std::string_view to_string(InitialState kind) {
  return kind == InitialState::Observer ? "observer" : "zero";
}

InitialState parse_initial_state(std::string_view text) {
  if (text == "zero") return InitialState::Zero;
  if (text == "observer") return InitialState::Observer;
  throw Error("unknown initial state '" + std::string(text) + "' (expected observer or zero)");
}

OptimizerKind parse_optimizer(std::string_view text) {
  if (text == "adam") return OptimizerKind::Adam;
  if (text == "lbfgs") return OptimizerKind::Lbfgs;
  throw Error("unknown optimizer '" + std::string(text) + "' (expected adam or lbfgs)");
}

std::string_view to_string(TrainStatus status) {
  switch (status) {
    case TrainStatus::Completed:
      return "completed";
    case TrainStatus::EarlyStopped:
      return "early_stopped";
    case TrainStatus::Interrupted:
      return "interrupted";
    case TrainStatus::NonFinite:
      return "non_finite";
    case TrainStatus::LineSearchFailed:
      return "line_search_failed";
    case TrainStatus::NoData:
      return "no_data";
  }
  return "unknown";
}

void TrainOptions::validate() const {
  auto fail = [](const std::string& what) { throw Error("invalid training option: " + what); };
  if (epochs < 1) fail("epochs must be >= 1 (got " + std::to_string(epochs) + ")");
  if (!(lr > 0.0) || !std::isfinite(lr)) fail("lr must be a positive finite number");
  if (window < 2) fail("window must be >= 2 samples (got " + std::to_string(window) + ")");
  if (warmup < 0 || warmup >= window) {
    fail("warmup must be in [0, window) samples (got " + std::to_string(warmup) + " with window " +
         std::to_string(window) + ")");
  }
  if (batch_windows < 0) fail("batch_windows must be >= 0 (0: all windows)");
  if (!(clip_norm >= 0.0)) fail("clip_norm must be >= 0 (0: off)");
  if (!(val_fraction >= 0.0 && val_fraction <= 0.9)) fail("val_fraction must be in [0, 0.9]");
  if (patience < 0) fail("patience must be >= 0 (0: off)");
  if (threads < 0) fail("threads must be >= 0 (0: all cores)");
  if (horizon < 0) fail("horizon must be >= 0 samples (0: none)");
  if (anchor_stride < 0) fail("anchor_stride must be >= 0 samples (0: consecutive windows)");
  if (linear_epochs < 0) fail("linear_epochs must be >= 0 (0: the ARX fit as it is)");
  for (std::size_t i = 0; i < random_outputs.size(); ++i) {
    if (random_outputs[i] < 0 || (i > 0 && random_outputs[i] <= random_outputs[i - 1]))
      fail("random_outputs must be increasing output indices");
  }
  if (min_steps < 0) fail("min_steps must be >= 0 (0: epochs alone)");
  if (patience_steps < 0) fail("patience_steps must be >= 0 (0: patience alone)");
  if (max_steps < 0) fail("max_steps must be >= 0 (0: no cap)");
  if (!(weight_decay >= 0.0) || !std::isfinite(weight_decay) || !(lr * weight_decay < 1.0))
    fail("weight_decay must be a finite number >= 0 with lr * weight_decay below 1 (0: off)");
  if (restarts < 1 || restarts > 1000) fail("restarts must be in [1, 1000]");
  if (val_blocks < 1 || val_blocks > 1000) fail("val_blocks must be in [1, 1000]");
  if (val_folds < 0 || val_folds == 1 || val_folds > 100)
    fail("val_folds must be 0 or in [2, 100]");
  if (val_folds > 0 && (val_fold < 0 || val_fold >= val_folds))
    fail("val_fold must be in [0, val_folds)");
  if (cv_folds < kCvAuto || cv_folds == 1 || cv_folds > 100)
    fail("cv_folds must be 0, auto or in [2, 100]");
  if (lbfgs.memory < 1) fail("lbfgs memory must be >= 1");
  if (!(adam.beta1 >= 0.0 && adam.beta1 < 1.0 && adam.beta2 >= 0.0 && adam.beta2 < 1.0))
    fail("Adam betas must be in [0, 1)");
}

void decay_layer_weights(const DynamicNetwork& network, VectorRef x, double factor) {
  for (int l = 0; l < static_cast<int>(network.spec().layers.size()); ++l) {
    const auto& o = network.offsets(l);
    x.segment(o.W, o.c - o.W) *= factor;
  }
}

std::uint64_t restart_seed(std::uint64_t seed, int k) {
  // SplitMix64 of the pair: neighbouring seeds and starts give unrelated streams.
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * static_cast<std::uint64_t>(k);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

DataSplit split_data(const std::vector<Sequence>& data, const TrainOptions& options) {
  DataSplit split;
  Index total = 0;
  for (const Sequence& s : data) total += s.inputs.rows();
  const Index held =
      static_cast<Index>(std::llround(options.val_fraction * static_cast<double>(total)));
  // The validation blocks on the samples counted over the sequences in order: val_blocks
  // blocks of held / val_blocks samples (the last one takes the remainder), block b ending at
  // total (b + 1) / val_blocks, so that the last one is the tail of the data.
  std::vector<std::pair<Index, Index>> blocks;  // [begin, end) in that count
  if (!options.val_sequences.empty()) {
    Index offset = 0;
    for (std::size_t s = 0; s < data.size(); ++s) {
      const Index T = data[s].inputs.rows();
      if (std::find(options.val_sequences.begin(), options.val_sequences.end(),
                    static_cast<int>(s)) != options.val_sequences.end())
        blocks.emplace_back(offset, offset + T);
      offset += T;
    }
  } else if (options.val_folds > 0) {
    const Index k = options.val_folds, f = options.val_fold;
    blocks.emplace_back(total * f / k, total * (f + 1) / k);
  } else {
    const Index count = held > 0 ? std::max<Index>(1, options.val_blocks) : 0;
    for (Index b = 0; b < count; ++b) {
      const Index end = b + 1 == count ? total : total * (b + 1) / count;
      const Index length = b + 1 == count ? held - (held / count) * (count - 1) : held / count;
      const Index begin = std::max(end - length, blocks.empty() ? Index{0} : blocks.back().second);
      blocks.emplace_back(begin, end);
    }
  }
  // Each sequence cut at the blocks' edges: training parts and validation parts in order. A
  // part not longer than the warm-up is dropped (no sample of it would count).
  Index offset = 0;
  for (const Sequence& seq : data) {
    const Index T = seq.inputs.rows();
    Index at = 0;
    auto take = [&](Index until, std::vector<Sequence>& parts) {
      if (until - at > options.warmup) {
        parts.push_back(
            {seq.inputs.middleRows(at, until - at), seq.outputs.middleRows(at, until - at)});
      }
      at = until;
    };
    for (const auto& [begin, end] : blocks) {
      const Index b = std::clamp(begin - offset, Index{0}, T);
      const Index e = std::clamp(end - offset, Index{0}, T);
      if (e <= b) continue;
      take(b, split.train);
      take(e, split.validation);
    }
    take(T, split.train);
    offset += T;
  }
  // Windows overlap by the warm-up so each sample after a part's first `warmup` counts once.
  const Index stride = options.window - options.warmup;
  for (std::size_t s = 0; s < split.train.size(); ++s) {
    const Index T = split.train[s].inputs.rows();
    for (Index start = 0;; start += stride) {
      const Index length = std::min(options.window, T - start);
      if (length <= options.warmup) break;
      split.windows.push_back({static_cast<int>(s), start, length});
      if (start + length >= T) break;
    }
  }
  return split;
}

namespace {

struct SlotResult {
  double J = 0.0;
  Index counted = 0;
  Vector gradient;
};

// Loss (and gradient) of each item in slots, items evaluated in parallel; reduced by the caller.
class Evaluator {
 public:
  Evaluator(const DynamicNetwork& network, int threads, InitialState initial_state)
      : network_(network),
        pool_(threads),
        observe_(initial_state == InitialState::Observer && linear_stack(network.spec()) >= 0) {
    workspaces_.resize(static_cast<std::size_t>(threads));
  }

  // Sums windows `items` (indices into `windows`) in the given order; returns the MSE and, when
  // gradient is non-null, its gradient.
  double windows(const DataSplit& split, const std::vector<Index>& items, const LossSpec& loss,
                 Vector* gradient, Index* counted) {
    slots_.resize(items.size());
    pool_.run(static_cast<Index>(items.size()), [&](Index i, int worker) {
      const TrainingWindow& w =
          split.windows[static_cast<std::size_t>(items[static_cast<std::size_t>(i)])];
      const Sequence& s = split.train[static_cast<std::size_t>(w.sequence)];
      SlotResult& r = slots_[static_cast<std::size_t>(i)];
      r.J = run(s.inputs.middleRows(w.start, w.length), s.outputs.middleRows(w.start, w.length),
                loss, workspaces_[static_cast<std::size_t>(worker)],
                gradient ? &r.gradient : nullptr, &r.counted);
    });
    return reduce(gradient, counted);
  }

  double sequences(const std::vector<Sequence>& data, const LossSpec& loss, Index* counted) {
    slots_.resize(data.size());
    pool_.run(static_cast<Index>(data.size()), [&](Index i, int worker) {
      const Sequence& s = data[static_cast<std::size_t>(i)];
      SlotResult& r = slots_[static_cast<std::size_t>(i)];
      r.J = run(s.inputs, s.outputs, loss, workspaces_[static_cast<std::size_t>(worker)], nullptr,
                &r.counted);
    });
    return reduce(nullptr, counted);
  }

 private:
  // One window or part: from a zero state, or with the observer over its warm-up and the loss
  // over the rest from the observed state (held constant in the gradient, as any initial state).
  double run(const ConstMatrixRef& inputs, const ConstMatrixRef& outputs, const LossSpec& loss,
             Workspace& ws, Vector* gradient, Index* counted) const {
    if (!observe_ || loss.warmup == 0 || inputs.rows() <= loss.warmup) {
      return network_.loss_and_gradient(inputs, outputs, loss, ws, gradient, Coordinates::Theta,
                                        nullptr, counted);
    }
    const Index w = loss.warmup, T = inputs.rows();
    const NetworkState state = observe_state(network_, inputs, outputs, w, ws);
    LossSpec rest = loss;
    rest.warmup = 0;
    return network_.loss_and_gradient(inputs.bottomRows(T - w), outputs.bottomRows(T - w), rest, ws,
                                      gradient, Coordinates::Theta, &state, counted);
  }

  // The fixed-order reduction that makes results independent of the thread count.
  double reduce(Vector* gradient, Index* counted) {
    double J = 0.0;
    Index N = 0;
    if (gradient) gradient->setZero(network_.parameter_count());
    for (const SlotResult& r : slots_) {
      J += r.J;
      N += r.counted;
      if (gradient) *gradient += r.gradient;
    }
    if (counted) *counted = N;
    if (N == 0) return std::numeric_limits<double>::quiet_NaN();
    // MSE = 2 J / (N n_y), J = 1/2 sum ||r||^2.
    const double scale = 2.0 / (static_cast<double>(N) * network_.outputs());
    if (gradient) *gradient *= scale;
    return J * scale;
  }

  const DynamicNetwork& network_;
  detail::WorkerPool pool_;
  bool observe_ = false;
  std::vector<Workspace> workspaces_;
  std::vector<SlotResult> slots_;
};

void check_shapes(const DynamicNetwork& network, const std::vector<Sequence>& data) {
  for (std::size_t i = 0; i < data.size(); ++i) {
    const Sequence& s = data[i];
    if (s.inputs.cols() != network.inputs() || s.outputs.cols() != network.outputs() ||
        s.inputs.rows() != s.outputs.rows()) {
      throw Error("training sequence " + std::to_string(i) + " is " +
                  std::to_string(s.inputs.rows()) + " x " + std::to_string(s.inputs.cols()) +
                  " inputs and " + std::to_string(s.outputs.rows()) + " x " +
                  std::to_string(s.outputs.cols()) + " outputs; the network has " +
                  std::to_string(network.inputs()) + " inputs and " +
                  std::to_string(network.outputs()) + " outputs");
    }
  }
}

}  // namespace

double sequence_loss(const DynamicNetwork& network, const std::vector<Sequence>& sequences,
                     Index warmup, Index horizon, int threads) {
  return sequence_loss(network, sequences, LossSpec{warmup, horizon}, threads);
}

double sequence_loss(const DynamicNetwork& network, const std::vector<Sequence>& sequences,
                     const LossSpec& loss, int threads, InitialState initial_state) {
  check_shapes(network, sequences);
  Evaluator evaluator(network, detail::resolve_threads(threads), initial_state);
  return evaluator.sequences(sequences, loss, nullptr);
}

int auto_cv_folds(const std::vector<Sequence>& data, const TrainOptions& options) {
  if (options.init_kind != InitKind::Linear || !options.initialize ||
      options.optimizer != OptimizerKind::Adam)
    return 0;
  TrainOptions plain = options;
  plain.cv_folds = 0;
  const auto windows = static_cast<Index>(split_data(data, plain).windows.size());
  const bool one_step = options.batch_windows == 0 || windows <= options.batch_windows;
  if (windows == 0 || !one_step) return 0;
  // Several sequences: one fold per sequence, at most kMaxSequenceFolds (whole sequences).
  const auto sequences = static_cast<int>(data.size());
  return sequences >= 2 ? std::min(sequences, kMaxSequenceFolds) : kAutoCvFolds;
}

namespace {
TrainSummary train_batch_cv(DynamicNetwork& network, const std::vector<Sequence>& data,
                            const TrainOptions& options, TrainerState& state,
                            const EpochCallback& on_epoch);

// `on_epoch` for an inner run (a random start, a fold, the folds' final run): each report
// labelled by `label` with where it belongs; the state passed on only when `checkpointable`
// (the starts and folds run again on resume, so they pass an empty one). Empty stays empty.
EpochCallback relabel(const EpochCallback& on_epoch, std::function<void(EpochReport&)> label,
                      bool checkpointable) {
  if (!on_epoch) return {};
  return [&on_epoch, label = std::move(label), checkpointable](const EpochReport& report,
                                                               const TrainerState& s) {
    EpochReport labelled = report;
    label(labelled);
    return on_epoch(labelled, checkpointable ? s : TrainerState{});
  };
}
}  // namespace

namespace {

// The budget in epochs: at least min_steps optimizer steps (at most max_steps), a patience of at
// least patience_steps steps.
struct Budget {
  Index batch = 0;  // windows per Adam step
  int epochs = 0;
  int patience = 0;  // 0: none
};

Budget epoch_budget(const TrainOptions& options, Index windows) {
  Budget b;
  b.batch = options.batch_windows == 0 ? windows : std::min(options.batch_windows, windows);
  const Index steps_per_epoch =
      options.optimizer == OptimizerKind::Adam ? (windows + b.batch - 1) / b.batch : 1;
  auto epochs_for = [&](Index epochs, Index steps) {
    const Index needed = (steps + steps_per_epoch - 1) / steps_per_epoch;
    return static_cast<int>(std::min<Index>(std::max(epochs, needed), 1'000'000'000));
  };
  b.epochs = epochs_for(options.epochs, options.min_steps);
  if (options.max_steps > 0) {
    const Index cap = (options.max_steps + steps_per_epoch - 1) / steps_per_epoch;
    b.epochs = static_cast<int>(std::max<Index>(1, std::min<Index>(b.epochs, cap)));
  }
  b.patience = options.patience == 0 ? 0 : epochs_for(options.patience, options.patience_steps);
  return b;
}

// Random starts (restarts > 1), trained to the end before the configured start, each on a copy
// of the network: random draws whose bypass, if any, is silent (and held there), so that the
// linear start competes with networks that owe it nothing. Their best parameters enter the
// configured start's state as its best so far (epoch 0), which its own epochs must beat. They
// are not checkpointed: a run stopped among them starts again (the same starts, seeded). Returns
// the interrupted start's number, or 0.
int run_random_starts(const DynamicNetwork& network, const std::vector<Sequence>& data,
                      const TrainOptions& options, const EpochCallback& on_epoch,
                      TrainerState& starts) {
  for (int k = 1; k < options.restarts; ++k) {
    DynamicNetwork candidate(network.spec());
    TrainOptions o = options;
    o.restarts = 1;
    o.seed = restart_seed(options.seed, k);
    o.init_kind = InitKind::Random;
    o.initialize = false;  // drawn here; then the draw itself is epoch 0
    Random draw(o.seed);
    candidate.initialize(draw, options.init);
    if (has_linear_bypass(candidate.spec())) silence_bypass(candidate);
    TrainerState s;
    const TrainSummary r = train_batch(candidate, data, o, s,
                                       relabel(
                                           on_epoch,
                                           [&](EpochReport& report) {
                                             report.start = k;
                                             report.starts = options.restarts;
                                           },
                                           false));
    if (r.status == TrainStatus::Interrupted) return k;
    starts.start_losses.push_back(r.best_loss);
    if (std::isfinite(r.best_loss) && r.best_loss < starts.best_loss) {
      starts.best_loss = r.best_loss;
      starts.best_parameters = candidate.parameters();
      starts.best_start = k;
    }
  }
  return 0;
}

// The state a run starts from: a fresh one (the configured start drawn or fitted, the random
// starts' best as its best so far) or the given one resumed (its random stream restored).
void start_state(DynamicNetwork& network, const std::vector<Sequence>& data,
                 const TrainOptions& options, bool fresh, const TrainerState& starts,
                 Random& random, TrainerState& state) {
  if (fresh) {
    if (options.init_kind == InitKind::Linear) {
      initialize_linear(network, data, options, random);
    } else if (options.initialize) {
      network.initialize(random, options.init);
    }
    state = TrainerState{};
    state.parameters = network.parameters();
    state.start_losses = starts.start_losses;
    if (starts.best_parameters.size() > 0) {
      state.best_loss = starts.best_loss;
      state.best_parameters = starts.best_parameters;
      state.best_start = starts.best_start;
    }
  } else {
    if (state.parameters.size() != network.parameter_count()) {
      throw Error("training state has " + std::to_string(state.parameters.size()) +
                  " parameters, the network " + std::to_string(network.parameter_count()));
    }
    random.set_state(state.random_state);
  }
}

// The summary of a run that ends here, and the network set to its kept parameters.
TrainSummary& finish(TrainSummary& summary, TrainStatus status, std::string message,
                     const TrainerState& state, const DataSplit& split, const TrainOptions& options,
                     DynamicNetwork& network) {
  summary.status = status;
  summary.message = std::move(message);
  summary.epochs_run = static_cast<int>(state.epoch);
  summary.best_epoch = static_cast<int>(state.best_epoch);
  summary.best_start = static_cast<int>(state.best_start);
  summary.start_losses = state.start_losses;
  summary.best_loss = std::isfinite(state.best_loss) ? state.best_loss : summary.best_loss;
  summary.curve = state.curve;
  summary.seconds = state.seconds;
  if (!state.curve.train.empty()) {
    summary.final_train_loss = state.curve.train.back();
    summary.final_val_loss = state.curve.val.back();
  }
  // Counted samples: every window's (validation part's) samples after its warm-up.
  summary.train_samples = 0;
  for (const TrainingWindow& w : split.windows) summary.train_samples += w.length - options.warmup;
  summary.val_samples = 0;
  for (const Sequence& v : split.validation)
    summary.val_samples += v.inputs.rows() - options.warmup;
  if (state.best_parameters.size() == network.parameter_count()) {
    network.set_parameters(state.best_parameters);
  } else {
    network.set_parameters(state.parameters);
  }
  return summary;
}

// One Adam epoch over the training windows in a shuffled order, `batch` windows per step; the
// linear start's bypass (parameters from `frozen_from` on) held. Returns the epoch's mean
// training loss, or NaN when a loss or gradient was not finite.
struct AdamEpoch {
  DynamicNetwork& network;
  Evaluator& evaluator;
  const DataSplit& split;
  const std::vector<Index>& all;
  const TrainOptions& options;
  Index batch;
  Index frozen_from;

  double run(Random& random, Adam& adam, Vector& x, Vector& gradient) const {
    std::vector<Index> order = all;
    random.shuffle(order);
    double weighted = 0.0;
    Index total = 0;
    for (std::size_t b0 = 0; b0 < order.size(); b0 += static_cast<std::size_t>(batch)) {
      const std::vector<Index> items(
          order.begin() + static_cast<std::ptrdiff_t>(b0),
          order.begin() + static_cast<std::ptrdiff_t>(std::min(order.size(), b0 + batch)));
      Index counted = 0;
      const double mse = evaluator.windows(split, items, options.loss(), &gradient, &counted);
      if (counted == 0) continue;
      if (!std::isfinite(mse) || !gradient.allFinite())
        return std::numeric_limits<double>::quiet_NaN();
      // The linear start's bypass is held: one Adam step moves every parameter by about lr,
      // which a pole at 0.998 turns into a drift (the first step took the Tartan validation
      // loss from 0.08 to 2.1); Adam trains the layers on what the linear model misses.
      if (frozen_from < gradient.size()) gradient.tail(gradient.size() - frozen_from).setZero();
      if (options.clip_norm > 0.0) {
        const double norm = gradient.norm();
        if (norm > options.clip_norm) gradient *= options.clip_norm / norm;
      }
      adam.step(x, gradient);
      if (options.weight_decay > 0.0)
        decay_layer_weights(network, x, 1.0 - options.lr * options.weight_decay);
      network.set_parameters(x);
      weighted += mse * static_cast<double>(counted);
      total += counted;
    }
    return weighted / static_cast<double>(std::max<Index>(total, 1));
  }
};

}  // namespace

TrainSummary train_batch(DynamicNetwork& network, const std::vector<Sequence>& data,
                         const TrainOptions& options, TrainerState& state,
                         const EpochCallback& on_epoch) {
  options.validate();
  check_shapes(network, data);
  if (options.cv_folds == TrainOptions::kCvAuto) {
    TrainOptions resolved = options;
    resolved.cv_folds = auto_cv_folds(data, options);
    resolved.cv_by_sequence = true;
    return train_batch(network, data, resolved, state, on_epoch);
  }
  if (options.cv_folds > 1) return train_batch_cv(network, data, options, state, on_epoch);
  using Clock = std::chrono::steady_clock;
  const int threads = detail::resolve_threads(options.threads);
  const DataSplit split = split_data(data, options);

  TrainSummary summary;
  summary.windows = static_cast<Index>(split.windows.size());
  if (split.windows.empty()) {
    summary.status = TrainStatus::NoData;
    summary.message = "no training window is longer than the warm-up (" +
                      std::to_string(options.warmup) + " samples)";
    return summary;
  }
  const bool has_val = !split.validation.empty();
  const Budget budget = epoch_budget(options, summary.windows);

  const bool fresh = !state.started();
  TrainerState starts;
  if (fresh && options.restarts > 1 && options.initialize) {
    if (const int k = run_random_starts(network, data, options, on_epoch, starts); k > 0) {
      summary.status = TrainStatus::Interrupted;
      summary.message = "stopped in random start " + std::to_string(k) + " of " +
                        std::to_string(options.restarts - 1) + " (not resumable: starts again)";
      state = TrainerState{};
      return summary;
    }
  }

  Random random(options.seed);
  // A start that is not a random draw (the linear start, or parameters given) is epoch 0: the
  // result is never worse than it on the validation parts.
  const bool score_start = fresh && (options.init_kind == InitKind::Linear || !options.initialize);
  start_state(network, data, options, fresh, starts, random, state);
  Vector x = state.parameters;
  network.set_parameters(x);

  AdamOptions adam_options = options.adam;
  adam_options.lr = options.lr;
  Adam adam(adam_options, state.adam);
  Lbfgs lbfgs(options.lbfgs, state.lbfgs);
  Evaluator evaluator(network, threads, options.initial_state);
  std::vector<Index> all(split.windows.size());
  std::iota(all.begin(), all.end(), Index{0});
  if (score_start) {
    const double start = has_val ? evaluator.sequences(split.validation, options.loss(), nullptr)
                                 : evaluator.windows(split, all, options.loss(), nullptr, nullptr);
    summary.start_loss = start;
    if (std::isfinite(start) && !(start >= state.best_loss)) {
      state.best_loss = start;
      state.best_parameters = x;
      state.best_start = 0;
    }
  }
  auto end = [&](TrainStatus status, std::string message) -> TrainSummary& {
    return finish(summary, status, std::move(message), state, split, options, network);
  };
  // Where the kept parameters come from, for the summary's message.
  auto best_text = [&]() {
    if (state.best_start > 0) {
      return "random start " + std::to_string(state.best_start) + " of " +
             std::to_string(options.restarts - 1) + " (it beat every epoch of the " +
             std::string(to_string(options.init_kind)) + " start)";
    }
    return "epoch " + std::to_string(state.best_epoch);
  };

  Vector gradient;
  // (Also after a warm start from such a model, whose init_kind is then random.)
  const Index frozen_from = has_linear_bypass(network.spec())
                                ? network.offsets(network.bypass_begin()).W
                                : network.parameter_count();
  const AdamEpoch adam_epoch{network, evaluator, split, all, options, budget.batch, frozen_from};
  while (state.epoch < budget.epochs) {
    const auto t0 = Clock::now();
    double train_loss = 0.0;
    if (options.optimizer == OptimizerKind::Adam) {
      train_loss = adam_epoch.run(random, adam, x, gradient);
    } else {
      const auto outcome = lbfgs.iterate(x, [&](const Vector& p, Vector& g) {
        network.set_parameters(p);
        return evaluator.windows(split, all, options.loss(), &g, nullptr);
      });
      network.set_parameters(x);
      if (outcome == LbfgsOutcome::NonFinite) {
        train_loss = std::numeric_limits<double>::quiet_NaN();
      } else if (outcome == LbfgsOutcome::LineSearchFailed) {
        state.lbfgs = lbfgs.state();
        return end(TrainStatus::LineSearchFailed,
                   "L-BFGS line search found no decrease after epoch " +
                       std::to_string(state.epoch) + " (converged to numerical precision)");
      } else {
        train_loss = lbfgs.state().value;
      }
    }
    if (!std::isfinite(train_loss)) {
      return end(TrainStatus::NonFinite,
                 "training loss became non-finite in epoch " + std::to_string(state.epoch + 1) +
                     "; kept the parameters of epoch " + std::to_string(state.best_epoch) +
                     " (try a smaller learning rate or gradient clipping)");
    }
    const double val_loss = has_val ? evaluator.sequences(split.validation, options.loss(), nullptr)
                                    : std::numeric_limits<double>::quiet_NaN();
    const double metric = has_val ? val_loss : train_loss;

    ++state.epoch;
    EpochReport report;
    report.epoch = static_cast<int>(state.epoch);
    report.epochs = budget.epochs;
    report.starts = options.restarts;
    report.train_loss = train_loss;
    report.val_loss = val_loss;
    if (metric < state.best_loss) {
      state.best_loss = metric;
      state.best_epoch = state.epoch;
      state.best_start = 0;
      state.best_parameters = x;
      report.improved = true;
    }
    state.parameters = x;
    state.adam = adam.state();
    state.lbfgs = lbfgs.state();
    state.random_state = random.state();
    state.curve.train.push_back(train_loss);
    state.curve.val.push_back(val_loss);
    report.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    state.seconds += report.seconds;

    if (on_epoch && !on_epoch(report, state)) {
      return end(TrainStatus::Interrupted, "stopped after epoch " + std::to_string(state.epoch));
    }
    if (budget.patience > 0 && state.epoch - state.best_epoch >= budget.patience) {
      return end(TrainStatus::EarlyStopped, "no improvement of the " +
                                                std::string(has_val ? "validation" : "training") +
                                                " loss for " + std::to_string(budget.patience) +
                                                " epochs; best " + best_text());
    }
  }
  return end(TrainStatus::Completed,
             "ran " + std::to_string(state.epoch) + " epochs; best " + best_text());
}

}  // namespace anemone::analysis

namespace anemone::analysis {

namespace {

// Cross-validated stopping (TrainOptions::cv_folds): the folds, then the chosen epoch count on all
// the data. The folds are not checkpointed: a resumed run repeats them (the same folds, seeded)
// and continues its final training from the state.
TrainSummary train_batch_cv(DynamicNetwork& network, const std::vector<Sequence>& data,
                            const TrainOptions& options, TrainerState& state,
                            const EpochCallback& on_epoch) {
  std::vector<std::vector<double>> curves;  // per fold: validation loss / the start's, epoch 0..
  std::vector<std::vector<double>> raw;
  bool starts_scored = true;  // every fold scored its start (a linear or given start)
  // With several sequences (segments, missions) the folds are whole sequences, sequence s of N
  // in fold s * K / N, as the choices' folds are (pipeline.hpp, choice_folds()): a new recording
  // is what the model meets next. One sequence: consecutive blocks of its samples.
  const int sequences = static_cast<int>(data.size());
  for (int f = 0; f < options.cv_folds; ++f) {
    DynamicNetwork fold(network.spec());
    fold.set_parameters(network.parameters());
    TrainOptions o = options;
    o.cv_folds = 0;
    if (options.cv_by_sequence && sequences >= 2) {
      for (int s = 0; s < sequences; ++s) {
        if (s * options.cv_folds / sequences == f) o.val_sequences.push_back(s);
      }
    } else {
      o.val_folds = options.cv_folds;
      o.val_fold = f;
    }
    TrainerState s;
    const TrainSummary r = train_batch(fold, data, o, s,
                                       relabel(
                                           on_epoch,
                                           [&](EpochReport& report) {
                                             report.fold = f + 1;
                                             report.folds = options.cv_folds;
                                           },
                                           false));
    if (r.status == TrainStatus::Interrupted) {
      TrainSummary summary;
      summary.status = TrainStatus::Interrupted;
      summary.message = "stopped in cross-validation fold " + std::to_string(f + 1) + " of " +
                        std::to_string(options.cv_folds) + " (the folds start again on resume)";
      return summary;
    }
    // The start's loss, or with a random start the first epoch's, is the fold's reference.
    std::vector<double> v = r.curve.val;
    if (std::isfinite(r.start_loss)) v.insert(v.begin(), r.start_loss);
    starts_scored = starts_scored && std::isfinite(r.start_loss);
    raw.push_back(v);
    std::vector<double> relative;
    relative.reserve(v.size());
    const double ref = v.empty() ? 1.0 : v.front();
    for (double x : v) relative.push_back(std::isfinite(x) && ref > 0 ? x / ref : 1e300);
    curves.push_back(std::move(relative));
  }
  // The epoch count with the lowest mean relative loss; a fold that stopped early keeps its last
  // value (what it reached, not its best). With a scored start, index 0 is the start.
  std::size_t longest = 0;
  for (const auto& c : curves) longest = std::max(longest, c.size());
  std::size_t best = 0;
  double best_mean = std::numeric_limits<double>::infinity();
  for (std::size_t e = 0; e < longest; ++e) {
    double sum = 0.0;
    for (const auto& c : curves) sum += c.empty() ? 1e300 : c[std::min(e, c.size() - 1)];
    const double mean = sum / static_cast<double>(curves.size());
    if (mean < best_mean) {
      best_mean = mean;
      best = e;
    }
  }
  const int chosen = static_cast<int>(starts_scored ? best : best + 1);  // epochs to train
  // The final run: the start on all the data as without folds (the linear start's refinement
  // judged by the validation tail, as by default), then `chosen` epochs on all the data without
  // validation, from that start (a warm start: itself epoch 0). A resumed final run continues
  // from its state and needs the start only when it is the answer.
  TrainOptions start_options = options;
  start_options.cv_folds = 0;
  if (!state.started() || chosen == 0) {
    Random random(options.seed);
    if (options.init_kind == InitKind::Linear) {
      initialize_linear(network, data, start_options, random);
    } else if (options.initialize) {
      network.initialize(random, options.init);
    }
  }
  const Vector start = network.parameters();
  TrainOptions final_options = start_options;
  final_options.initialize = false;  // a warm start from `start`: not initialized again
  final_options.init_kind = InitKind::Random;
  final_options.restarts = 1;
  final_options.val_fraction = 0.0;
  final_options.patience = 0;
  final_options.patience_steps = 0;
  final_options.min_steps = 0;
  final_options.max_steps = 0;
  final_options.epochs = std::max(chosen, 1);
  // Fold 0 of `folds`: the final run, checkpointable.
  TrainSummary summary = train_batch(
      network, data, final_options, state,
      relabel(
          on_epoch, [&](EpochReport& report) { report.folds = options.cv_folds; }, true));
  if (chosen == 0) {
    // Trained one epoch for the summary's counts; the start is what the folds chose.
    network.set_parameters(start);
    state.best_parameters = start;
    state.best_epoch = 0;
    summary.best_epoch = 0;
    summary.message = "cross-validation over " + std::to_string(options.cv_folds) +
                      " folds kept the start (no epoch count beat it on average)";
  } else {
    summary.message = "cross-validation over " + std::to_string(options.cv_folds) +
                      " folds chose " + std::to_string(chosen) + " epochs; " + summary.message;
  }
  summary.cv_epochs = chosen;
  summary.cv_curves = std::move(raw);
  return summary;
}

}  // namespace

}  // namespace anemone::analysis
