// The batch trainer: learning, determinism across thread counts, stability, splits, stopping.

#include <catch2/catch.hpp>
#include <cmath>

#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/normalization.hpp"
#include "anemone/schema/error.hpp"
#include "engine_fixtures.hpp"

using namespace anemone::analysis;

namespace {

DynamicNetwork small_network(int P = 2, int Q = 2) {
  ArchitectureOptions arch;
  arch.inputs = 2;
  arch.outputs = 2;
  arch.hidden = {6};
  arch.P = P;
  arch.Q = Q;
  return DynamicNetwork(make_network_spec(arch));
}

TrainOptions quick_options() {
  TrainOptions o;
  o.epochs = 12;
  o.window = 200;
  o.warmup = 20;
  o.batch_windows = 3;
  o.lr = 0.01;
  o.val_fraction = 0.2;
  o.patience = 0;
  o.seed = 5;
  return o;
}

}  // namespace

TEST_CASE("Adam and L-BFGS both reduce the simulation error of a simulated system",
          "[analysis][batch]") {
  Random random(1);
  const auto data = anemone::test::simulated_system(random, 2, 800);
  for (OptimizerKind kind : {OptimizerKind::Adam, OptimizerKind::Lbfgs}) {
    INFO(to_string(kind));
    DynamicNetwork net = small_network();
    TrainOptions o = quick_options();
    o.optimizer = kind;
    o.epochs = kind == OptimizerKind::Adam ? 40 : 25;
    TrainerState state;
    const TrainSummary s = train_batch(net, data, o, state);
    REQUIRE(s.curve.train.size() == static_cast<std::size_t>(s.epochs_run));
    CHECK((s.status == TrainStatus::Completed || s.status == TrainStatus::LineSearchFailed));
    CHECK(s.epochs_run >= 10);
    CHECK(s.curve.train.back() < 0.5 * s.curve.train.front());
    CHECK(s.curve.val.back() < 0.5 * s.curve.val.front());
    // The network holds the best epoch's parameters: its validation loss is best_loss.
    const DataSplit split = split_data(data, o);
    CHECK(sequence_loss(net, split.validation, o.warmup, o.horizon) == s.best_loss);
    CHECK(s.best_loss == s.curve.val[static_cast<std::size_t>(s.best_epoch - 1)]);
  }
}

TEST_CASE("the same seed gives the same model bit for bit with one and two threads",
          "[analysis][batch]") {
  Random random(2);
  const auto data = anemone::test::simulated_system(random, 3, 500);
  for (OptimizerKind kind : {OptimizerKind::Adam, OptimizerKind::Lbfgs}) {
    INFO(to_string(kind));
    std::vector<Vector> results;
    std::vector<std::vector<double>> curves;
    for (int threads : {1, 2, 3}) {
      DynamicNetwork net = small_network();
      TrainOptions o = quick_options();
      o.optimizer = kind;
      o.threads = threads;
      o.horizon = kind == OptimizerKind::Adam ? 0 : 50;
      TrainerState state;
      train_batch(net, data, o, state);
      results.push_back(net.parameters());
      curves.push_back(state.curve.train);
    }
    CHECK(results[0] == results[1]);
    CHECK(results[0] == results[2]);
    CHECK(curves[0] == curves[1]);
  }
  // And a different seed gives a different model.
  DynamicNetwork a = small_network(), b = small_network();
  TrainOptions o = quick_options();
  TrainerState sa, sb;
  train_batch(a, data, o, sa);
  o.seed = 6;
  train_batch(b, data, o, sb);
  CHECK(a.parameters() != b.parameters());
}

TEST_CASE("an aggressive step size never moves a pole onto or outside the unit circle",
          "[analysis][batch][stability]") {
  Random random(3);
  const auto data = anemone::test::simulated_system(random, 1, 600);
  DynamicNetwork net = small_network(3, 1);
  TrainOptions o = quick_options();
  o.lr = 2.0;  // hundreds of times a sensible Adam step
  o.clip_norm = 0.0;
  o.epochs = 15;
  o.batch_windows = 1;
  double max_modulus = 0.0;
  int epochs_seen = 0;
  TrainerState state;
  train_batch(net, data, o, state, [&](const EpochReport&, const TrainerState& st) {
    DynamicNetwork probe = net;
    probe.set_parameters(st.parameters);
    max_modulus = std::max(max_modulus, probe.max_pole_modulus());
    ++epochs_seen;
    return true;
  });
  CHECK(epochs_seen > 0);
  CHECK(max_modulus > 0.99);  // the steps drove poles to the edge of the parametrization
  CHECK(max_modulus < 1.0);
  CHECK(net.max_pole_modulus() < 1.0);
}

TEST_CASE("validation is the end of the data and windows never cross segments",
          "[analysis][batch]") {
  std::vector<Sequence> data(3);
  const Index lengths[3] = {1000, 700, 300};
  for (int s = 0; s < 3; ++s) {
    data[s].inputs = Matrix::Constant(lengths[s], 2, s);
    data[s].outputs = Matrix::Constant(lengths[s], 2, s);
    for (Index k = 0; k < lengths[s]; ++k) data[s].inputs(k, 1) = static_cast<double>(k);
  }
  TrainOptions o;
  o.window = 300;
  o.warmup = 30;
  o.val_fraction = 0.25;  // 500 of 2000 samples: all of segment 2 and the last 200 of segment 1
  const DataSplit split = split_data(data, o);
  REQUIRE(split.validation.size() == 2);
  CHECK(split.validation[0].inputs.rows() == 200);
  CHECK(split.validation[0].inputs(0, 0) == 1.0);
  CHECK(split.validation[0].inputs(0, 1) == 500.0);
  CHECK(split.validation[1].inputs.rows() == 300);
  REQUIRE(split.train.size() == 2);
  CHECK(split.train[1].inputs.rows() == 500);
  // Every training sample after each part's warm-up is counted exactly once.
  std::vector<std::vector<int>> counted(2);
  for (std::size_t p = 0; p < 2; ++p)
    counted[p].assign(static_cast<std::size_t>(split.train[p].inputs.rows()), 0);
  for (const TrainingWindow& w : split.windows) {
    REQUIRE(w.start + w.length <= split.train[static_cast<std::size_t>(w.sequence)].inputs.rows());
    CHECK(w.length <= o.window);
    for (Index k = w.start + o.warmup; k < w.start + w.length; ++k)
      ++counted[static_cast<std::size_t>(w.sequence)][static_cast<std::size_t>(k)];
  }
  for (std::size_t p = 0; p < 2; ++p)
    for (std::size_t k = 0; k < counted[p].size(); ++k)
      CHECK(counted[p][k] == (k < static_cast<std::size_t>(o.warmup) ? 0 : 1));
}

TEST_CASE("validation blocks are spread over the data, the last at its end", "[analysis][batch]") {
  // Segments of 1000, 700 and 300 samples: the count runs 0-999, 1000-1699, 1700-1999. Column
  // 0 holds the segment, column 1 the sample's index in it.
  std::vector<Sequence> data(3);
  const Index lengths[3] = {1000, 700, 300};
  for (int s = 0; s < 3; ++s) {
    data[s].inputs = Matrix::Constant(lengths[s], 2, s);
    data[s].outputs = Matrix::Constant(lengths[s], 2, s);
    for (Index k = 0; k < lengths[s]; ++k) data[s].inputs(k, 1) = static_cast<double>(k);
  }
  TrainOptions o;
  o.window = 300;
  o.warmup = 30;
  o.val_fraction = 0.2;  // 400 samples in 4 blocks of 100 ending at 500, 1000, 1500 and 2000
  o.val_blocks = 4;
  const DataSplit split = split_data(data, o);
  auto first = [](const Sequence& p) {
    return std::pair<double, double>{p.inputs(0, 0), p.inputs(0, 1)};
  };
  REQUIRE(split.validation.size() == 4);
  CHECK(first(split.validation[0]) == std::pair<double, double>{0, 400});
  CHECK(first(split.validation[1]) == std::pair<double, double>{0, 900});
  CHECK(first(split.validation[2]) == std::pair<double, double>{1, 400});
  CHECK(first(split.validation[3]) == std::pair<double, double>{2, 200});
  for (const Sequence& v : split.validation) CHECK(v.inputs.rows() == 100);
  // Training parts: what lies between the blocks, per segment, in order.
  REQUIRE(split.train.size() == 5);
  const std::pair<double, double> starts[5] = {{0, 0}, {0, 500}, {1, 0}, {1, 500}, {2, 0}};
  const Index rows[5] = {400, 400, 400, 200, 200};
  for (int p = 0; p < 5; ++p) {
    INFO("training part " << p);
    CHECK(first(split.train[static_cast<std::size_t>(p)]) == starts[p]);
    CHECK(split.train[static_cast<std::size_t>(p)].inputs.rows() == rows[p]);
  }
  for (const TrainingWindow& w : split.windows)
    CHECK(w.start + w.length <= split.train[static_cast<std::size_t>(w.sequence)].inputs.rows());

  // One block is the tail, as before; a block whose part is within the warm-up is dropped
  // from validation and still kept out of training.
  o.val_blocks = 1;
  const DataSplit tail = split_data(data, o);
  REQUIRE(tail.validation.size() == 2);  // segment 1's last 100, all of segment 2
  CHECK(first(tail.validation[0]) == std::pair<double, double>{1, 600});
  o.val_fraction = 0.01;  // 20 samples in 2 blocks of 10, within the warm-up of 30
  o.val_blocks = 2;
  const DataSplit tiny = split_data(data, o);
  CHECK(tiny.validation.empty());
  REQUIRE(tiny.train.size() == 3);
  CHECK(tiny.train[0].inputs.rows() == 990);
  CHECK(tiny.train[2].inputs.rows() == 290);
}

TEST_CASE("a cross-validation fold validates on its block of the data", "[analysis][batch]") {
  // Two segments of 600 and 400 samples, counted 0-599 and 600-999; fold 1 of 4 is 250-499,
  // fold 2 is 500-749 (the end of segment 0 and the start of segment 1).
  std::vector<Sequence> data(2);
  const Index lengths[2] = {600, 400};
  for (int s = 0; s < 2; ++s) {
    data[s].inputs = Matrix::Constant(lengths[s], 2, s);
    data[s].outputs = Matrix::Constant(lengths[s], 2, s);
    for (Index k = 0; k < lengths[s]; ++k) data[s].inputs(k, 1) = static_cast<double>(k);
  }
  TrainOptions o;
  o.window = 200;
  o.warmup = 20;
  o.val_folds = 4;
  o.val_fold = 1;
  auto first = [](const Sequence& p) {
    return std::pair<double, double>{p.inputs(0, 0), p.inputs(0, 1)};
  };
  const DataSplit one = split_data(data, o);
  REQUIRE(one.validation.size() == 1);
  CHECK(first(one.validation[0]) == std::pair<double, double>{0, 250});
  CHECK(one.validation[0].inputs.rows() == 250);
  REQUIRE(one.train.size() == 3);
  CHECK(one.train[0].inputs.rows() == 250);
  CHECK(first(one.train[1]) == std::pair<double, double>{0, 500});
  CHECK(one.train[2].inputs.rows() == 400);
  o.val_fold = 2;
  const DataSplit two = split_data(data, o);
  REQUIRE(two.validation.size() == 2);
  CHECK(first(two.validation[0]) == std::pair<double, double>{0, 500});
  CHECK(two.validation[0].inputs.rows() == 100);
  CHECK(first(two.validation[1]) == std::pair<double, double>{1, 0});
  CHECK(two.validation[1].inputs.rows() == 150);
  o.val_fold = 4;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("val_fold"));
  o = TrainOptions{};
  o.cv_folds = 1;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("cv_folds"));
}

TEST_CASE("cross-validated stopping trains the epoch count its folds agree on, on all the data",
          "[analysis][batch]") {
  Random random(12);
  const auto data = anemone::test::simulated_system(random, 2, 600);
  TrainOptions o = quick_options();
  o.cv_folds = 3;
  DynamicNetwork net = small_network();
  TrainerState state;
  std::vector<int> folds_seen;
  const TrainSummary s =
      train_batch(net, data, o, state, [&](const EpochReport& r, const TrainerState& st) {
        CHECK(st.started() == (r.fold == 0));  // the folds are not checkpointable
        if (folds_seen.empty() || folds_seen.back() != r.fold) folds_seen.push_back(r.fold);
        return true;
      });
  CHECK(folds_seen == std::vector<int>{1, 2, 3, 0});
  REQUIRE(s.cv_curves.size() == 3);
  // Each fold's curve is that fold trained alone (a random start: epochs 1.., no start loss).
  for (int f = 0; f < 3; ++f) {
    INFO("fold " << f);
    DynamicNetwork alone = small_network();
    TrainOptions of = o;
    of.cv_folds = 0;
    of.val_folds = 3;
    of.val_fold = f;
    TrainerState sf;
    CHECK(train_batch(alone, data, of, sf).curve.val == s.cv_curves[static_cast<std::size_t>(f)]);
  }
  // The chosen count minimizes the mean over the folds of the loss relative to the fold's first.
  std::size_t best = 0;
  double best_mean = std::numeric_limits<double>::infinity();
  for (std::size_t e = 0; e < s.cv_curves[0].size(); ++e) {
    double sum = 0.0;
    for (const auto& c : s.cv_curves) sum += c[e] / c[0];
    if (sum / 3.0 < best_mean) {
      best_mean = sum / 3.0;
      best = e;
    }
  }
  CHECK(s.cv_epochs == static_cast<int>(best) + 1);
  // Then exactly that many epochs on all the data, without validation, from the seed's draw.
  CHECK(s.epochs_run == s.cv_epochs);
  CHECK(s.val_samples == 0);
  DynamicNetwork final_run = small_network();
  Random draw(o.seed);
  final_run.initialize(draw, o.init);
  TrainOptions of = o;
  of.cv_folds = 0;
  of.initialize = false;
  of.val_fraction = 0.0;
  of.epochs = s.cv_epochs;
  TrainerState sf;
  train_batch(final_run, data, of, sf);
  CHECK(net.parameters() == final_run.parameters());

  // Stopped in a fold: nothing to resume. Stopped in the final run after its first epoch: the
  // resumed run repeats the folds and continues the final run to the same parameters.
  REQUIRE(s.cv_epochs >= 2);
  DynamicNetwork a = small_network();
  TrainerState as;
  CHECK(train_batch(a, data, o, as, [](const EpochReport& r, const TrainerState&) {
          return r.fold == 0;
        }).status == TrainStatus::Interrupted);
  CHECK_FALSE(as.started());
  DynamicNetwork b = small_network();
  TrainerState bs;
  train_batch(b, data, o, bs,
              [](const EpochReport& r, const TrainerState&) { return r.fold != 0 || r.epoch < 1; });
  REQUIRE(bs.epoch == 1);
  DynamicNetwork resumed = small_network();
  const TrainSummary rs = train_batch(resumed, data, o, bs);
  CHECK(rs.cv_epochs == s.cv_epochs);
  CHECK(resumed.parameters() == net.parameters());
}

TEST_CASE("a non-finite loss stops training with a clear status", "[analysis][batch]") {
  Random random(4);
  auto data = anemone::test::simulated_system(random, 1, 600);
  data[0].outputs(300, 1) = std::numeric_limits<double>::quiet_NaN();
  DynamicNetwork net = small_network();
  TrainOptions o = quick_options();
  o.val_fraction = 0.0;
  TrainerState state;
  const TrainSummary s = train_batch(net, data, o, state);
  CHECK(s.status == TrainStatus::NonFinite);
  CHECK_THAT(s.message, Catch::Contains("non-finite"));
  CHECK(net.parameters().allFinite());
}

TEST_CASE("early stopping halts after `patience` epochs without improvement", "[analysis][batch]") {
  Random random(5);
  const auto data = anemone::test::simulated_system(random, 2, 400);
  DynamicNetwork net = small_network();
  TrainOptions o = quick_options();
  o.lr = 0.3;  // large enough that the validation loss stops improving quickly
  o.epochs = 200;
  o.patience = 3;
  TrainerState state;
  const TrainSummary s = train_batch(net, data, o, state);
  REQUIRE(s.status == TrainStatus::EarlyStopped);
  CHECK(s.epochs_run == s.best_epoch + 3);
  CHECK(s.epochs_run < 200);
}

TEST_CASE("the epoch callback sees every epoch and can interrupt; the state resumes exactly",
          "[analysis][batch]") {
  Random random(6);
  const auto data = anemone::test::simulated_system(random, 2, 500);
  for (OptimizerKind kind : {OptimizerKind::Adam, OptimizerKind::Lbfgs}) {
    INFO(to_string(kind));
    TrainOptions o = quick_options();
    o.optimizer = kind;
    DynamicNetwork whole = small_network();
    TrainerState ws;
    std::vector<int> seen;
    train_batch(whole, data, o, ws, [&](const EpochReport& r, const TrainerState&) {
      seen.push_back(r.epoch);
      CHECK(r.epochs == o.epochs);
      return true;
    });
    CHECK(seen.size() == static_cast<std::size_t>(ws.epoch));
    CHECK(seen.front() == 1);

    DynamicNetwork split = small_network();
    TrainerState ss;
    const TrainSummary first = train_batch(
        split, data, o, ss, [](const EpochReport& r, const TrainerState&) { return r.epoch < 5; });
    CHECK(first.status == TrainStatus::Interrupted);
    CHECK(ss.epoch == 5);
    DynamicNetwork resumed = small_network();  // a fresh object, as after loading a checkpoint
    train_batch(resumed, data, o, ss);
    CHECK(ss.epoch == ws.epoch);
    CHECK(resumed.parameters() == whole.parameters());
    CHECK(ss.curve.train == ws.curve.train);
  }
}

TEST_CASE("step budgets extend epochs and patience on data with few windows per epoch",
          "[analysis][batch]") {
  Random random(7);
  const auto data = anemone::test::simulated_system(random, 1, 700);
  TrainOptions o = quick_options();  // 560 training samples in windows of 200: 3 windows
  o.batch_windows = 1;               // 3 Adam steps per epoch
  o.epochs = 4;
  o.min_steps = 20;  // ceil(20 / 3) = 7 epochs
  DynamicNetwork net = small_network();
  TrainerState state;
  TrainSummary s = train_batch(net, data, o, state, [](const EpochReport& r, const TrainerState&) {
    CHECK(r.epochs == 7);
    return true;
  });
  REQUIRE(split_data(data, o).windows.size() == 3);
  CHECK(s.status == TrainStatus::Completed);
  CHECK(s.epochs_run == 7);
  o.min_steps = 6;  // fewer steps than the epochs give: the epochs rule
  state = TrainerState{};
  CHECK(train_batch(net, data, o, state).epochs_run == 4);

  // Patience in steps: lr large enough that the validation loss stops improving quickly.
  o.lr = 0.3;
  o.epochs = 200;
  o.min_steps = 0;
  o.patience = 2;
  o.patience_steps = 12;  // ceil(12 / 3) = 4 epochs
  state = TrainerState{};
  s = train_batch(net, data, o, state);
  REQUIRE(s.status == TrainStatus::EarlyStopped);
  CHECK(s.epochs_run == s.best_epoch + 4);
  CHECK_THAT(s.message, Catch::Contains("for 4 epochs"));
}

TEST_CASE("restarts keep the start best on validation; each random start is its documented draw",
          "[analysis][batch]") {
  Random random(8);
  const auto data = anemone::test::simulated_system(random, 2, 600);
  TrainOptions o = quick_options();
  o.restarts = 3;
  DynamicNetwork net = small_network();
  TrainerState state;
  std::vector<int> starts_seen;
  const TrainSummary s =
      train_batch(net, data, o, state, [&](const EpochReport& r, const TrainerState& st) {
        CHECK(r.starts == 3);
        // Random starts are not checkpointable: an empty state.
        CHECK(st.started() == (r.start == 0));
        if (starts_seen.empty() || starts_seen.back() != r.start) starts_seen.push_back(r.start);
        return true;
      });
  CHECK(starts_seen == std::vector<int>{1, 2, 0});
  REQUIRE(s.start_losses.size() == 2);

  // Random start k: the draw of restart_seed(seed, k), trained alone from it.
  for (int k = 1; k <= 2; ++k) {
    INFO("start " << k);
    DynamicNetwork alone = small_network();
    Random draw(restart_seed(o.seed, k));
    alone.initialize(draw, o.init);
    TrainOptions ok = o;
    ok.restarts = 1;
    ok.seed = restart_seed(o.seed, k);
    ok.initialize = false;
    TrainerState sk;
    CHECK(train_batch(alone, data, ok, sk).best_loss == s.start_losses[k - 1]);
  }
  // The configured start alone.
  DynamicNetwork plain = small_network();
  TrainOptions o1 = o;
  o1.restarts = 1;
  TrainerState s1;
  const TrainSummary first = train_batch(plain, data, o1, s1);
  CHECK(restart_seed(o.seed, 1) != restart_seed(o.seed + 1, 1));
  CHECK(restart_seed(o.seed, 1) != restart_seed(o.seed, 2));

  // The kept parameters are the best of the three, and the network holds them.
  const double best = std::min({first.best_loss, s.start_losses[0], s.start_losses[1]});
  CHECK(s.best_loss == best);
  const DataSplit split = split_data(data, o);
  CHECK(sequence_loss(net, split.validation, o.warmup, o.horizon) == s.best_loss);
  if (s.best_start == 0) {
    CHECK(first.best_loss == best);
    CHECK(net.parameters() == plain.parameters());
  } else {
    CHECK(s.start_losses[static_cast<std::size_t>(s.best_start - 1)] == best);
  }
}

TEST_CASE("a run with restarts stopped and resumed equals an uninterrupted one",
          "[analysis][batch]") {
  Random random(9);
  const auto data = anemone::test::simulated_system(random, 2, 500);
  TrainOptions o = quick_options();
  o.restarts = 2;
  DynamicNetwork whole = small_network();
  TrainerState ws;
  const TrainSummary ref = train_batch(whole, data, o, ws);

  // Stopped inside the random start: nothing to resume, a rerun starts again.
  DynamicNetwork a = small_network();
  TrainerState as;
  const TrainSummary stopped = train_batch(
      a, data, o, as, [](const EpochReport& r, const TrainerState&) { return r.start == 0; });
  CHECK(stopped.status == TrainStatus::Interrupted);
  CHECK_FALSE(as.started());

  // Stopped in the configured start after epoch 5: its state carries the random start's best.
  DynamicNetwork b = small_network();
  TrainerState bs;
  train_batch(b, data, o, bs, [](const EpochReport& r, const TrainerState&) {
    return r.start != 0 || r.epoch < 5;
  });
  REQUIRE(bs.epoch == 5);
  DynamicNetwork resumed = small_network();
  const TrainSummary rs = train_batch(resumed, data, o, bs);
  CHECK(resumed.parameters() == whole.parameters());
  CHECK(rs.best_loss == ref.best_loss);
  CHECK(rs.best_start == ref.best_start);
  CHECK(rs.start_losses == ref.start_losses);
}

TEST_CASE("weight decay shrinks the layers' input weights after each Adam step and nothing else",
          "[analysis][batch]") {
  // decay_layer_weights: every layer's W block scaled, every other parameter (biases, numerators,
  // poles, slopes, the bypass) untouched.
  NetworkSpec spec = make_network_spec([] {
    ArchitectureOptions arch;
    arch.inputs = 2;
    arch.outputs = 2;
    arch.hidden = {4, 3};
    return arch;
  }());
  spec.bypass = {LayerSpec{4, 2, 2, Activation::Identity, true, false},
                 LayerSpec{2, 0, 0, Activation::Identity, false, false}};
  DynamicNetwork net(spec);
  Random random(9);
  Vector x(net.parameter_count());
  for (Index i = 0; i < x.size(); ++i) x(i) = random.uniform(-1.0, 1.0);
  Vector decayed = x;
  decay_layer_weights(net, decayed, 0.75);
  Vector expected = x;
  Index scaled = 0;
  for (int l = 0; l < static_cast<int>(spec.layers.size()); ++l) {
    const auto& o = net.offsets(l);
    expected.segment(o.W, o.c - o.W) *= 0.75;
    scaled += o.c - o.W;
  }
  CHECK(scaled == 2 * 4 + 4 * 3 + 3 * 2);
  CHECK(decayed == expected);

  // In the trainer: one Adam step per epoch (every window in one batch), so after one epoch the
  // decayed run's parameters are the plain run's with the factor 1 - lr * weight_decay applied
  // to the W blocks, exactly.
  const auto data = anemone::test::simulated_system(random, 2, 400);
  TrainOptions o = quick_options();
  o.epochs = 1;
  o.batch_windows = 0;
  o.val_fraction = 0.0;
  Vector after[2];
  for (int decay = 0; decay < 2; ++decay) {
    DynamicNetwork trained = small_network();
    o.weight_decay = decay ? 20.0 : 0.0;
    TrainerState state;
    train_batch(trained, data, o, state);
    after[decay] = state.parameters;
  }
  const DynamicNetwork shape = small_network();
  Vector plain_decayed = after[0];
  decay_layer_weights(shape, plain_decayed, 1.0 - o.lr * 20.0);
  CHECK(after[1] == plain_decayed);
  CHECK(after[1] != after[0]);
}

TEST_CASE("invalid training options are refused with the option's name", "[analysis][batch]") {
  TrainOptions o;
  o.warmup = o.window;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("warmup"));
  o = TrainOptions{};
  o.lr = -1.0;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("lr"));
  o = TrainOptions{};
  o.val_fraction = 1.0;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("val_fraction"));
  o = TrainOptions{};
  o.weight_decay = -0.1;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("weight_decay"));
  o.weight_decay = 1.0 / o.lr;  // a factor of 0: every weight gone after one step
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("weight_decay"));
  CHECK_THROWS_AS(parse_optimizer("sgd"), anemone::Error);
  DynamicNetwork net = small_network();
  std::vector<Sequence> wrong(1);
  wrong[0].inputs = Matrix::Zero(100, 3);
  wrong[0].outputs = Matrix::Zero(100, 2);
  TrainerState state;
  CHECK_THROWS_WITH(train_batch(net, wrong, TrainOptions{}, state), Catch::Contains("3 inputs"));
}

TEST_CASE("normalization maps training data to zero mean and unit spread and back",
          "[analysis][normalization]") {
  std::vector<Matrix> inputs = {Matrix(3, 2), Matrix(2, 2)};
  inputs[0] << 1, 5, 2, 5, 3, 5;
  inputs[1] << 4, 5, 5, 5;
  std::vector<Matrix> outputs = {Matrix(3, 1), Matrix(2, 1)};
  outputs[0] << 1000.0, 1001.0, 1002.0;
  outputs[1] << 1003.0, 1004.0;
  const Normalization n = Normalization::fit(
      inputs, outputs, {{"u", "N", false}, {"c", "N", false}}, {{"heading", "deg", true}});
  CHECK(n.input_mean[0] == 3.0);
  CHECK(n.input_std[0] == Approx(std::sqrt(2.0)).epsilon(1e-15));
  CHECK(n.input_std[1] == 1.0);  // constant channel
  CHECK(n.output_mean[0] == 1002.0);
  const Matrix z = n.normalize_outputs(outputs[0]);
  CHECK(z(0, 0) == Approx(-2.0 / std::sqrt(2.0)).epsilon(1e-14));
  CHECK((n.denormalize_outputs(z) - outputs[0]).cwiseAbs().maxCoeff() <= 1e-12);
  CHECK(n.output_channels[0].is_angle);
  std::vector<Matrix> bad = {Matrix::Constant(2, 1, std::numeric_limits<double>::infinity())};
  CHECK_THROWS_WITH(Normalization::fit(inputs, bad, {}, {{"depth", "m", false}}),
                    Catch::Contains("depth"));
}

TEST_CASE("cross-validated stopping's auto folds are whole sequences when there are several",
          "[analysis][batch]") {
  Random random(21);
  TrainOptions o;
  o.init_kind = InitKind::Linear;
  o.window = 200;
  o.warmup = 20;
  o.batch_windows = 0;  // one Adam step an epoch: where auto applies
  // One sequence: 3 blocks; several: one fold per sequence, at most 5.
  CHECK(auto_cv_folds(anemone::test::simulated_system(random, 1, 600), o) == kAutoCvFolds);
  CHECK(auto_cv_folds(anemone::test::simulated_system(random, 2, 300), o) == 2);
  CHECK(auto_cv_folds(anemone::test::simulated_system(random, 7, 100), o) == kMaxSequenceFolds);
  // A fold of whole sequences validates on exactly them and trains on the rest.
  const auto data = anemone::test::simulated_system(random, 3, 300);
  TrainOptions v = o;
  v.val_fraction = 0.2;  // ignored: the named sequences are the validation
  v.val_sequences = {1};
  const DataSplit split = split_data(data, v);
  REQUIRE(split.validation.size() == 1);
  CHECK(split.validation[0].inputs == data[1].inputs);
  REQUIRE(split.train.size() == 2);
  CHECK(split.train[0].inputs == data[0].inputs);
  CHECK(split.train[1].inputs == data[2].inputs);
}
