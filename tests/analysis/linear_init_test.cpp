// The bypass stack and the linear start of `train --init linear` (linear_init.hpp).

#include <catch2/catch.hpp>
#include <cmath>
#include <complex>

#include "anemone/analysis/arx.hpp"
#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/linear_init.hpp"
#include "anemone/analysis/network.hpp"
#include "anemone/analysis/random.hpp"

using namespace anemone::analysis;

namespace {

Matrix noise(Random& random, Index rows, Index cols, double scale = 1.0) {
  Matrix m(rows, cols);
  for (Index j = 0; j < cols; ++j)
    for (Index i = 0; i < rows; ++i) m(i, j) = scale * random.normal();
  return m;
}

// Smooth random inputs (first-order filtered noise), T x m.
Matrix smooth_inputs(Random& random, Index T, Index m) {
  Matrix u = noise(random, T, m);
  for (Index k = 1; k < T; ++k) u.row(k) = 0.9 * u.row(k - 1) + 0.45 * u.row(k);
  return u;
}

// A nonlinear two-output system with slow linear dynamics and a saturation: y0 follows a
// second-order filter of u0 - 0.5 u1 through tanh, y1 a first-order filter of u1 u2 and u0.
Matrix plant(const Matrix& u, Random& random) {
  const Index T = u.rows();
  Matrix y = Matrix::Zero(T, 2);
  double x1 = 0, x2 = 0, z = 0;
  for (Index k = 0; k < T; ++k) {
    const double drive = u(k, 0) - 0.5 * u(k, 1);
    const double nx1 = 1.6 * x1 - 0.68 * x2 + 0.1 * drive;
    x2 = x1;
    x1 = nx1;
    z = 0.93 * z + 0.07 * (0.8 * u(k, 1) * u(k, 2) + 0.5 * u(k, 0));
    y(k, 0) = std::tanh(x1) + 0.02 * random.normal();
    y(k, 1) = z + 0.02 * random.normal();
  }
  return y;
}

// The ARX model's free run from a zero initial state (inputs and outputs before sample 0 are
// zero): what the bypass must reproduce.
Matrix arx_zero_state(const ArxModel& arx, const Matrix& u) {
  const Index T = u.rows(), ny = static_cast<Index>(arx.channels.size());
  Matrix y = Matrix::Zero(T, ny);
  for (Index o = 0; o < ny; ++o) {
    const ArxChannel& ch = arx.channels[static_cast<std::size_t>(o)];
    for (Index k = 0; k < T; ++k) {
      double v = ch.c;
      for (Index i = 1; i <= ch.a.size(); ++i)
        if (k - i >= 0) v -= ch.a[i - 1] * y(k - i, o);
      for (Index j = 0; j < u.cols(); ++j)
        for (Index i = 0; i < ch.orders.nb; ++i) {
          const Index lag = ch.orders.nk + i;
          if (k - lag >= 0) v += ch.b(j, i) * u(k - lag, j);
        }
      y(k, o) = v;
    }
  }
  return y;
}

NetworkSpec linear_spec(int inputs, int outputs, std::vector<int> hidden) {
  ArchitectureOptions arch;
  arch.inputs = inputs;
  arch.outputs = outputs;
  arch.hidden = std::move(hidden);
  NetworkSpec spec = make_network_spec(arch);
  spec.bypass = linear_bypass(inputs, outputs);
  return spec;
}

}  // namespace

TEST_CASE("a network with a bypass outputs the sum of its two stacks", "[analysis][linear]") {
  Random random(5);
  NetworkSpec spec = linear_spec(3, 2, {6});
  spec.bypass[0].P = 2;  // any stack, not only the linear one
  spec.bypass[0].activation = Activation::Tanh;
  DynamicNetwork net(spec);
  net.initialize(random);
  NetworkSpec main_only = spec;
  main_only.bypass.clear();
  DynamicNetwork main(main_only), bypass(bypass_only(spec));
  const Vector v = net.parameters();
  const Index split = net.offsets(net.bypass_begin()).W;
  main.set_parameters(v.head(split));
  bypass.set_parameters(v.tail(v.size() - split));
  CHECK(bypass_parameters(net) == v.tail(v.size() - split));

  // 5000 samples: the blocked free run (2048-sample blocks with carried state) included.
  const Matrix u = smooth_inputs(random, 5000, 3);
  const Matrix y = net.simulate(u);
  const Matrix expected = main.simulate(u) + bypass.simulate(u);
  CHECK((y - expected).cwiseAbs().maxCoeff() == 0.0);
  // The state covers both stacks: two calls equal one.
  NetworkState state = net.zero_state();
  REQUIRE(state.layers.size() == spec.layers.size() + spec.bypass.size());
  Matrix halves(5000, 2);
  halves.topRows(1700) = net.simulate(u.topRows(1700), &state);
  halves.bottomRows(3300) = net.simulate(u.bottomRows(3300), &state);
  CHECK((halves - y).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("the bypass set from an ARX fit runs the ARX model, and the layers start at zero",
          "[analysis][linear]") {
  Random random(11);
  const Matrix u = smooth_inputs(random, 3000, 3);
  const Matrix y = plant(u, random);
  const ArxModel arx = fit_linear_model({Sequence{u, y}});
  REQUIRE(arx.channels.size() == 2);
  for (const auto& ch : arx.channels) REQUIRE(ch.max_pole < kPoleRadius - 1e-6);

  DynamicNetwork net(linear_spec(3, 2, {8}));
  net.initialize(random);
  set_bypass(net, arx);
  silence_main_stack(net);
  const Matrix out = net.simulate(u);
  const Matrix reference = arx_zero_state(arx, u);
  const double scale = reference.cwiseAbs().maxCoeff();
  INFO("ARX orders " << describe(arx.channels[0].orders) << ", "
                     << describe(arx.channels[1].orders));
  CHECK((out - reference).cwiseAbs().maxCoeff() <= 1e-10 * scale);
}

TEST_CASE("the linear start is the ARX fit of all the training data, as eval's baseline",
          "[analysis][linear]") {
  // The validation tail included: the start is the ARX model that eval prints as its baseline
  // (fitted on every training segment), not one fitted on 80 % of the data.
  Random random(12);
  const Matrix u = smooth_inputs(random, 3000, 3);
  const Matrix y = plant(u, random);
  const std::vector<Sequence> data{Sequence{u, y}};
  TrainOptions o;
  o.linear_epochs = 0;  // the ARX fit as it is
  o.val_fraction = 0.2;
  DynamicNetwork net(linear_spec(3, 2, {8}));
  Random init(3);
  initialize_linear(net, data, o, init);
  const Matrix reference = arx_zero_state(fit_linear_model(data), u);
  const Matrix head_only =
      arx_zero_state(fit_linear_model(split_data(data, o).train), u);  // what it is not
  const Matrix out = net.simulate(u);
  const double scale = reference.cwiseAbs().maxCoeff();
  CHECK((out - reference).cwiseAbs().maxCoeff() <= 1e-10 * scale);
  CHECK((out - head_only).cwiseAbs().maxCoeff() > 1e-6 * scale);
}

TEST_CASE("training from the linear start never ends worse than the linear model",
          "[analysis][linear]") {
  Random random(21);
  const Matrix u = smooth_inputs(random, 4000, 3);
  const Matrix y = plant(u, random);
  const std::vector<Sequence> data = {{u, y}};

  for (double val_fraction : {0.0, 0.25}) {
    TrainOptions options;
    options.init_kind = InitKind::Linear;
    options.epochs = 30;
    options.window = 500;
    options.val_fraction = val_fraction;
    options.seed = 3;

    // Before the first step: the network is the (refined) linear model, the layers silent.
    DynamicNetwork start(linear_spec(3, 2, {8}));
    Random draw(options.seed);
    initialize_linear(start, data, options, draw);
    NetworkSpec main_only = start.spec();
    main_only.bypass.clear();
    DynamicNetwork main(main_only), linear(bypass_only(start.spec()));
    const Vector v = start.parameters();
    main.set_parameters(v.head(start.offsets(start.bypass_begin()).W));
    linear.set_parameters(bypass_parameters(start));
    CHECK(main.simulate(u).cwiseAbs().maxCoeff() == 0.0);
    CHECK((start.simulate(u) - linear.simulate(u)).cwiseAbs().maxCoeff() == 0.0);

    DynamicNetwork net(linear_spec(3, 2, {8}));
    TrainerState state;
    const TrainSummary summary = train_batch(net, data, options, state);
    INFO("val_fraction " << val_fraction << ": " << summary.message);
    CHECK(summary.status != TrainStatus::NonFinite);
    const DataSplit split = split_data(data, options);
    const auto loss = [&](const DynamicNetwork& n, const std::vector<Sequence>& part) {
      return sequence_loss(n, part, options.loss());
    };
    // Selection is by validation loss when there is validation, by training loss otherwise:
    // the kept parameters are never worse than the start on that data.
    const auto& selected = val_fraction > 0 ? split.validation : split.train;
    CHECK(loss(net, selected) <= loss(start, selected));
    if (val_fraction == 0.0) CHECK(loss(net, split.train) < loss(start, split.train));
  }
}

TEST_CASE("the linear start needs the linear bypass", "[analysis][linear]") {
  Random random(2);
  const Matrix u = smooth_inputs(random, 600, 3);
  const std::vector<Sequence> data = {{u, plant(u, random)}};
  ArchitectureOptions arch;
  arch.inputs = 3;
  DynamicNetwork plain(make_network_spec(arch));
  TrainOptions options;
  options.init_kind = InitKind::Linear;
  options.epochs = 2;
  options.window = 300;
  TrainerState state;
  CHECK_THROWS_WITH(train_batch(plain, data, options, state),
                    Catch::Contains("--init linear needs the network's linear bypass"));
}

TEST_CASE("the observer recovers a linear system's non-zero initial state from the warm-up",
          "[analysis][linear]") {
  // A known ARX system (poles at radius 0.84 and a constant term), two inputs; the segment starts
  // 80 samples into a run, so its initial state (past outputs and inputs) is far from zero.
  ArxModel truth;
  truth.inputs = 2;
  ArxChannel ch;
  ch.orders = {2, 2, 1};
  ch.a = Vector{{-1.5, 0.7}};
  ch.b = Matrix{{0.4, -0.2}, {0.1, 0.3}};
  ch.c = 0.05;
  truth.channels = {ch};
  Random random(8);
  const Matrix u_all = smooth_inputs(random, 480, 2);
  const Matrix y_all = arx_zero_state(truth, u_all);
  const Matrix u = u_all.bottomRows(400), y = y_all.bottomRows(400);
  REQUIRE(y.topRows(5).cwiseAbs().maxCoeff() > 0.5);  // a state that matters

  DynamicNetwork net(linear_spec(2, 1, {4}));
  net.initialize(random);
  set_bypass(net, truth);
  silence_main_stack(net);
  const Index warmup = 6;
  const Matrix observed = simulate_observed(net, u, y, warmup);
  const double scale = y.cwiseAbs().maxCoeff();
  CHECK((observed.bottomRows(400 - warmup) - y.bottomRows(400 - warmup)).cwiseAbs().maxCoeff() <=
        1e-9 * scale);
  // From a zero state the same model is visibly off (what the observer fixes).
  const Matrix zero = net.simulate(u);
  CHECK((zero.bottomRows(400 - warmup) - y.bottomRows(400 - warmup)).cwiseAbs().maxCoeff() >
        0.01 * scale);
  // It reads only the warm-up: later measurements do not change the output.
  Matrix altered = y;
  altered.bottomRows(400 - warmup).setConstant(1e6);
  CHECK(simulate_observed(net, u, altered, warmup) == observed);
  // The same model trained with the observer (its linear stack only, as the refinement trains
  // it) sees the windows' true states: its loss is zero.
  DynamicNetwork linear(bypass_only(net.spec()));
  linear.set_parameters(bypass_parameters(net));
  const LossSpec loss{warmup, 0, 0};
  CHECK(sequence_loss(linear, {Sequence{u, y}}, loss, 1, InitialState::Observer) <= 1e-18);
  CHECK(sequence_loss(linear, {Sequence{u, y}}, loss, 1, InitialState::Zero) > 1e-4);
}

TEST_CASE("too little data for the ARX fit leaves the bypass silent and the layers random",
          "[analysis][linear]") {
  // Windows of 4 samples: no ARX row fits its largest lags, so there is no linear model.
  Random random(4);
  std::vector<Sequence> data;
  for (int s = 0; s < 30; ++s) {
    const Matrix u = smooth_inputs(random, 4, 3);
    data.push_back({u, plant(u, random)});
  }
  TrainOptions options;
  options.init_kind = InitKind::Linear;
  options.window = 4;
  options.warmup = 1;
  options.val_fraction = 0;
  options.epochs = 3;
  DynamicNetwork net(linear_spec(3, 2, {4}));
  TrainerState state;
  const TrainSummary summary = train_batch(net, data, options, state);
  CHECK(summary.status == TrainStatus::Completed);
  const int sum = net.bypass_begin() + 1;
  CHECK(net.layers()[static_cast<std::size_t>(sum)].W.cwiseAbs().maxCoeff() == 0.0);
  CHECK(net.layers()[static_cast<std::size_t>(net.bypass_begin() - 1)].W.cwiseAbs().maxCoeff() >
        0.0);
}

TEST_CASE(
    "cross-validated stopping: each fold's linear start never sees its block, the final run "
    "starts from the linear start on all the data",
    "[analysis][linear]") {
  Random random(6);
  const Matrix u = smooth_inputs(random, 3000, 3);
  const std::vector<Sequence> data = {{u, plant(u, random)}};
  TrainOptions options;
  options.init_kind = InitKind::Linear;
  options.initial_state = InitialState::Observer;
  options.window = 200;
  options.warmup = 20;
  options.batch_windows = 4;
  options.epochs = 15;
  options.lr = 0.01;
  options.patience = 0;
  options.linear_epochs = 40;
  options.seed = 3;
  TrainOptions cv = options;
  cv.cv_folds = 3;
  DynamicNetwork net(linear_spec(3, 2, {4}));
  TrainerState state;
  const TrainSummary s = train_batch(net, data, cv, state);
  REQUIRE(s.cv_curves.size() == 3);
  REQUIRE(s.cv_epochs > 0);  // the final run trains (the case that needs its start right)

  // Fold f's start: the ARX fit on the fold's training parts (then refined on them), scored on
  // block f; the curve's first entry is that loss.
  for (int f = 0; f < 3; ++f) {
    INFO("fold " << f);
    TrainOptions fold = options;
    fold.val_folds = 3;
    fold.val_fold = f;
    DynamicNetwork start(linear_spec(3, 2, {4}));
    Random draw(options.seed);
    initialize_linear(start, data, fold, draw);
    const DataSplit split = split_data(data, fold);
    const double loss = sequence_loss(start, split.validation, fold.loss(), 1, fold.initial_state);
    CHECK(s.cv_curves[static_cast<std::size_t>(f)].front() == loss);
  }

  // The final run: the linear start of a run without folds, then cv_epochs epochs on all the
  // data without validation.
  DynamicNetwork expected(linear_spec(3, 2, {4}));
  Random draw(options.seed);
  initialize_linear(expected, data, options, draw);
  // (Not the start refined without validation, which on these data is another one.)
  DynamicNetwork unvalidated(linear_spec(3, 2, {4}));
  TrainOptions no_val = options;
  no_val.val_fraction = 0.0;
  Random draw2(options.seed);
  initialize_linear(unvalidated, data, no_val, draw2);
  REQUIRE(unvalidated.parameters() != expected.parameters());
  TrainOptions warm = options;
  warm.init_kind = InitKind::Random;
  warm.initialize = false;
  warm.val_fraction = 0.0;
  warm.epochs = s.cv_epochs;
  TrainerState ws;
  train_batch(expected, data, warm, ws);
  CHECK(net.parameters() == expected.parameters());
}

TEST_CASE("dominant_denominator keeps the slowest poles, a complex pair together",
          "[analysis][linear][poles]") {
  using C = std::complex<double>;
  const C pair(0.9, 0.3);
  // Roots 0.5, 0.9 +- 0.3i, -0.2: order 2 takes the pair (modulus 0.95), order 1 the real 0.5.
  const std::vector<C> roots = {0.5, pair, std::conj(pair), -0.2};
  const Vector a2 = dominant_denominator(roots, 2);
  CHECK(a2[0] == Approx(-1.8));             // -(r + conj r) = -2 Re r
  CHECK(a2[1] == Approx(std::norm(pair)));  // |r|^2
  const Vector a1 = dominant_denominator(roots, 1);
  CHECK(a1[0] == Approx(-0.5));
  const Vector a4 = dominant_denominator(roots, 4);  // all four: the polynomial itself
  Vector expect = Vector::Zero(4);
  {
    std::vector<C> poly = {1.0};
    for (const C& r : roots) {
      poly.push_back(0.0);
      for (std::size_t i = poly.size() - 1; i > 0; --i) poly[i] -= r * poly[i - 1];
    }
    for (Index i = 0; i < 4; ++i) expect[i] = poly[static_cast<std::size_t>(i) + 1].real();
  }
  CHECK((a4 - expect).cwiseAbs().maxCoeff() < 1e-12);
  // A root on the unit circle is scaled inside the parametrization's radius.
  const Vector edge = dominant_denominator({C(1.0, 0.0)}, 2);
  CHECK(edge[0] == Approx(-(kPoleRadius - 1e-6)));
  CHECK(edge[1] == 0.0);
}

TEST_CASE("seeded layer poles are the linear model's dominant poles, and the start is unchanged",
          "[analysis][linear][poles]") {
  Random random(21);
  const Matrix u = smooth_inputs(random, 3000, 3);
  const Matrix y = plant(u, random);
  const std::vector<Sequence> data = {Sequence{u, y}};
  TrainOptions options;
  options.init_kind = InitKind::Linear;
  options.linear_epochs = 0;
  DynamicNetwork plain(linear_spec(3, 2, {8}));
  Random r1(5);
  initialize_linear(plain, data, options, r1);
  options.linear_poles = true;
  DynamicNetwork seeded(linear_spec(3, 2, {8}));
  Random r2(5);
  initialize_linear(seeded, data, options, r2);

  // The main stack is silenced either way: the same output, the linear model's.
  CHECK((seeded.simulate(u) - plain.simulate(u)).cwiseAbs().maxCoeff() < 1e-12);
  const int first = seeded.bypass_begin(), group = 4;
  for (int l = 0; l < first; ++l) {
    const Layer& L = seeded.layers()[static_cast<std::size_t>(l)];
    for (Index i = 0; i < L.spec.neurons; ++i) {
      const int o = static_cast<int>(i % 2);
      const Vector want = dominant_denominator(seeded.poles(first, o * group), L.spec.P);
      INFO("layer " << l << " neuron " << i);
      CHECK((L.A.row(i).transpose() - want).cwiseAbs().maxCoeff() < 1e-9);
    }
  }
  // The slowest pole of output 0's linear model is in the first layer.
  double slowest = 0;
  for (const auto& p : seeded.poles(first, 0)) slowest = std::max(slowest, std::abs(p));
  double layer0 = 0;
  for (const auto& p : seeded.poles(0, 0)) layer0 = std::max(layer0, std::abs(p));
  CHECK(layer0 == Approx(std::min(slowest, kPoleRadius - 1e-6)).epsilon(1e-9));
  // The numerators were rescaled, the input weights kept.
  CHECK(seeded.layers()[0].W == plain.layers()[0].W);
}

TEST_CASE(
    "a released output starts from the layers' random draw, its linear path silent and "
    "unobserved; the others from the linear model",
    "[analysis][linear][outputs]") {
  Random random(31);
  const Matrix u = smooth_inputs(random, 2000, 3);
  const Matrix y = plant(u, random);
  const std::vector<Sequence> data = {Sequence{u, y}};
  TrainOptions options;
  options.init_kind = InitKind::Linear;
  options.linear_epochs = 0;
  DynamicNetwork linear(linear_spec(3, 2, {8}));
  Random r1(6);
  initialize_linear(linear, data, options, r1);
  options.random_outputs = {1};
  DynamicNetwork released(linear_spec(3, 2, {8}));
  Random r2(6);
  initialize_linear(released, data, options, r2);

  // The layers as drawn from the same seed, the bypass silenced: what output 1 must be.
  DynamicNetwork drawn(linear_spec(3, 2, {8}));
  Random r3(6);
  drawn.initialize(r3, options.init);
  silence_bypass(drawn);
  const Matrix out = released.simulate(u);
  const Matrix want_layers = drawn.simulate(u);
  const Matrix want_linear = linear.simulate(u);
  REQUIRE(want_layers.col(1).cwiseAbs().maxCoeff() > 1e-3);  // the draw's output is not zero
  CHECK((out.col(1) - want_layers.col(1)).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((out.col(0) - want_linear.col(0)).cwiseAbs().maxCoeff() < 1e-12);
  // The observer tracks output 0 only: output 1's warm-up is the network's own output.
  const Index warmup = 6;
  const Matrix observed = simulate_observed(released, u, y, warmup);
  CHECK((observed.col(1) - out.col(1)).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((observed.topRows(warmup).col(0) - y.topRows(warmup).col(0)).cwiseAbs().maxCoeff() < 1e-9);
  // An output that does not exist is an error.
  options.random_outputs = {2};
  DynamicNetwork bad(linear_spec(3, 2, {8}));
  Random r4(6);
  CHECK_THROWS_WITH(initialize_linear(bad, data, options, r4),
                    Catch::Contains("output 2 does not exist"));
}
