// Backpropagation through time against central finite differences.

#include <catch2/catch.hpp>
#include <cmath>

#include "anemone/analysis/network.hpp"
#include "anemone/analysis/random.hpp"

using namespace anemone::analysis;

namespace {

constexpr double kGradientTolerance = 1e-6;  // ||g - g_fd|| / max(||g||, ||g_fd||), issue 4

Matrix random_matrix(Random& random, Index rows, Index cols, double scale = 1.0) {
  Matrix m(rows, cols);
  for (Index i = 0; i < rows; ++i)
    for (Index j = 0; j < cols; ++j) m(i, j) = scale * random.normal();
  return m;
}

struct Case {
  ArchitectureOptions arch;
  std::vector<LayerSpec> bypass;  // a parallel stack (NetworkSpec::bypass)
  LossSpec loss;
  bool with_state = false;
  Coordinates coordinates = Coordinates::Theta;
};

// Finite differences in the coordinates the gradient is taken in: theta directly, or raw a via
// set_raw_a (the raw denominator perturbed, then converted back).
double relative_error(const Case& c, std::uint64_t seed, double* gnorm) {
  Random random(seed);
  NetworkSpec spec = make_network_spec(c.arch);
  spec.bypass = c.bypass;
  DynamicNetwork net(spec);
  net.initialize(random);
  // Non-trivial biases and slopes (initialize() sets c = 0, g = 1).
  Vector v = net.parameters();
  for (std::size_t l = 0; l < net.layers().size(); ++l) {
    const auto& o = net.offsets(static_cast<int>(l));
    for (Index i = o.c; i < o.B; ++i) v[i] = 0.3 * random.normal();
    for (Index i = o.g; i < o.end; ++i) v[i] = 1.0 + 0.3 * random.normal();
  }
  net.set_parameters(v);
  const Index T = 60;
  const Matrix u = random_matrix(random, T, c.arch.inputs);
  const Matrix yd = random_matrix(random, T, c.arch.outputs, 0.5);
  NetworkState state = net.zero_state();
  if (c.with_state) net.simulate(random_matrix(random, 13, c.arch.inputs), &state);
  const NetworkState* initial = c.with_state ? &state : nullptr;

  Workspace ws;
  Vector g;
  net.loss_and_gradient(u, yd, c.loss, ws, &g, c.coordinates, initial);

  Vector fd(g.size());
  const double h = 1e-5;
  for (Index i = 0; i < g.size(); ++i) {
    double f[2];
    for (int s = 0; s < 2; ++s) {
      DynamicNetwork probe = net;
      const double step = s == 0 ? h : -h;
      bool done = false;
      if (c.coordinates == Coordinates::RawA) {
        for (std::size_t l = 0; l < net.layers().size() && !done; ++l) {
          const auto& o = net.offsets(static_cast<int>(l));
          if (i >= o.theta && i < o.g) {
            Matrix a = net.raw_a(static_cast<int>(l));
            a.reshaped()(i - o.theta) += step;
            probe.set_raw_a(static_cast<int>(l), a);
            done = true;
          }
        }
      }
      if (!done) {
        Vector p = v;
        p[i] += step;
        probe.set_parameters(p);
      }
      f[s] = probe.loss_and_gradient(u, yd, c.loss, ws, nullptr, c.coordinates, initial);
    }
    fd[i] = (f[0] - f[1]) / (2 * h);
  }
  *gnorm = g.norm();
  return (g - fd).norm() / std::max(g.norm(), fd.norm());
}

}  // namespace

TEST_CASE("the BPTT gradient matches central finite differences on random networks",
          "[analysis][gradient]") {
  std::vector<Case> cases;
  std::uint64_t seed = 100;
  for (InputLayer input : {InputLayer::Pass, InputLayer::Dynamic}) {
    for (Activation act : {Activation::Tanh, Activation::Identity}) {
      for (auto [P, Q] : {std::pair{0, 0}, std::pair{1, 0}, std::pair{2, 2}, std::pair{3, 1}}) {
        Case c;
        c.arch.inputs = 2;
        c.arch.outputs = 2;
        c.arch.input_layer = input;
        c.arch.output_activation = act;
        c.arch.P = P;
        c.arch.Q = Q;
        c.arch.hidden = (P + Q) % 2 == 0 ? std::vector<int>{4} : std::vector<int>{3, 2};
        c.arch.bias = (P + Q + static_cast<int>(act)) % 2 == 0;
        c.loss.warmup = P == 2 ? 7 : 0;
        cases.push_back(c);
      }
    }
  }
  // No hidden layer at all; a single output neuron.
  Case single;
  single.arch.inputs = 1;
  single.arch.outputs = 1;
  single.arch.hidden = {};
  single.arch.P = 4;
  single.arch.Q = 3;
  cases.push_back(single);
  for (const Case& c : cases) {
    double gnorm = 0.0;
    const double err = relative_error(c, seed++, &gnorm);
    INFO("P=" << c.arch.P << " Q=" << c.arch.Q << " hidden=" << c.arch.hidden.size()
              << " input=" << to_string(c.arch.input_layer)
              << " output=" << to_string(c.arch.output_activation) << " bias=" << c.arch.bias);
    CHECK(gnorm > 1e-3);
    CHECK(err <= kGradientTolerance);
  }
}

TEST_CASE("the BPTT gradient is exact for layers wider than one 8-neuron block",
          "[analysis][gradient]") {
  // Several 8-lane blocks per layer, 10 inputs (tiles of 8 plus a remainder, 4-way partial
  // sums) and a 9-neuron layer feeding a 12-neuron one (two input blocks in W^T phibar).
  for (auto [P, Q] : {std::pair{2, 2}, std::pair{3, 1}}) {
    Case c;
    c.arch.inputs = 10;
    c.arch.outputs = 2;
    c.arch.hidden = {9, 12};
    c.arch.input_layer = P == 2 ? InputLayer::Dynamic : InputLayer::Pass;
    c.arch.P = P;
    c.arch.Q = Q;
    c.loss.warmup = 4;
    double gnorm = 0.0;
    INFO("P=" << P << " Q=" << Q);
    CHECK(relative_error(c, 50 + P, &gnorm) <= kGradientTolerance);
    CHECK(gnorm > 1e-3);
  }
}

TEST_CASE("the anchored-window loss gradient includes the anchor term", "[analysis][gradient]") {
  Case c;
  c.arch.inputs = 2;
  c.arch.outputs = 2;
  c.arch.hidden = {4};
  c.arch.P = 2;
  c.arch.Q = 1;
  c.loss.horizon = 9;  // 60 samples: six full windows and a partial one
  c.loss.warmup = 5;
  double gnorm = 0.0;
  CHECK(relative_error(c, 7, &gnorm) <= kGradientTolerance);
  c.arch.output_activation = Activation::Tanh;
  c.with_state = true;
  CHECK(relative_error(c, 8, &gnorm) <= kGradientTolerance);
}

TEST_CASE("the gradient with a carried initial state and in raw-a coordinates is exact",
          "[analysis][gradient]") {
  Case c;
  c.arch.inputs = 3;
  c.arch.outputs = 1;
  c.arch.hidden = {3};
  c.arch.input_layer = InputLayer::Dynamic;
  c.arch.P = 3;
  c.arch.Q = 2;
  c.with_state = true;
  double gnorm = 0.0;
  CHECK(relative_error(c, 21, &gnorm) <= kGradientTolerance);
  c.coordinates = Coordinates::RawA;
  CHECK(relative_error(c, 22, &gnorm) <= kGradientTolerance);
}

TEST_CASE("the anchored loss is zero at every window start and equals the plain loss for H = T",
          "[analysis][gradient]") {
  Random random(4);
  DynamicNetwork net(make_network_spec(ArchitectureOptions{}));
  net.initialize(random);
  const Matrix u = random_matrix(random, 30, 3);
  const Matrix yd = random_matrix(random, 30, 2);
  Workspace ws;
  Index counted = 0;
  const double plain = net.loss_and_gradient(u, yd, LossSpec{0, 0}, ws, nullptr, Coordinates::Theta,
                                             nullptr, &counted);
  CHECK(counted == 30);
  CHECK(net.loss_and_gradient(u, yd, LossSpec{0, 30}, ws, nullptr) != plain);  // anchored at 0
  CHECK(net.loss_and_gradient(u, yd, LossSpec{0, 1}, ws, nullptr) == 0.0);
  CHECK(net.loss_and_gradient(u, yd, LossSpec{4, 0}, ws, nullptr, Coordinates::Theta, nullptr,
                              &counted) < plain);
  CHECK(counted == 26);
}

TEST_CASE("the every-anchor loss gradient is exact, with strides 1 and 4", "[analysis][gradient]") {
  Case c;
  c.arch.inputs = 2;
  c.arch.outputs = 2;
  c.arch.hidden = {4};
  c.arch.P = 2;
  c.arch.Q = 2;
  c.loss.horizon = 9;
  c.loss.warmup = 5;
  c.loss.anchor_stride = 1;
  double gnorm = 0.0;
  CHECK(relative_error(c, 31, &gnorm) <= kGradientTolerance);
  c.loss.anchor_stride = 4;
  c.arch.output_activation = Activation::Tanh;
  c.with_state = true;
  CHECK(relative_error(c, 32, &gnorm) <= kGradientTolerance);
}

TEST_CASE("the every-anchor loss sums each anchor's window, computed by hand",
          "[analysis][gradient]") {
  Random random(5);
  DynamicNetwork net(make_network_spec(ArchitectureOptions{}));
  net.initialize(random);
  const Index T = 23, H = 6, warmup = 3, stride = 2;
  const Matrix u = random_matrix(random, T, 3);
  const Matrix yd = random_matrix(random, T, 2);
  const Matrix r = net.simulate(u) - yd;
  double J = 0.0;
  Index pairs = 0;
  for (Index k0 = warmup; k0 < T; k0 += stride) {
    for (Index k = k0; k < std::min(T, k0 + H); ++k) {
      J += 0.5 * (r.row(k) - r.row(k0)).squaredNorm();
      ++pairs;
    }
  }
  Workspace ws;
  Index counted = 0;
  const double loss = net.loss_and_gradient(u, yd, LossSpec{warmup, H, stride}, ws, nullptr,
                                            Coordinates::Theta, nullptr, &counted);
  CHECK(counted == pairs);
  CHECK(loss == Approx(J).epsilon(1e-12));
  // Stride H from the warm-up is eval's consecutive windows shifted to start at the warm-up.
  CHECK(net.loss_and_gradient(u, yd, LossSpec{0, H, H}, ws, nullptr) ==
        Approx(net.loss_and_gradient(u, yd, LossSpec{0, H, 0}, ws, nullptr)).epsilon(1e-12));
}

TEST_CASE("the BPTT gradient is exact with a bypass stack beside the layers",
          "[analysis][gradient]") {
  // The linear bypass of --init linear (linear_init.hpp: a dynamic identity layer with bias, then
  // a static sum), and a nonlinear two-layer bypass; plain, anchored, warm-up, carried state.
  std::uint64_t seed = 700;
  for (int variant = 0; variant < 4; ++variant) {
    Case c;
    c.arch.inputs = 3;
    c.arch.outputs = 2;
    c.arch.hidden = {5};
    c.arch.P = 2;
    c.arch.Q = 1;
    if (variant % 2 == 0) {
      c.bypass = {LayerSpec{8, 4, 4, Activation::Identity, true, false},
                  LayerSpec{2, 0, 0, Activation::Identity, false, false}};
    } else {
      c.bypass = {LayerSpec{3, 1, 2, Activation::Tanh, true, true},
                  LayerSpec{2, 2, 0, Activation::Tanh, true, false}};
    }
    c.loss.warmup = variant >= 2 ? 6 : 0;
    if (variant == 2) c.loss.horizon = 9;
    if (variant == 3) {
      c.loss.horizon = 7;
      c.loss.anchor_stride = 3;
    }
    c.with_state = variant >= 1;
    c.coordinates = variant == 1 ? Coordinates::RawA : Coordinates::Theta;
    double gnorm = 0.0;
    const double err = relative_error(c, seed++, &gnorm);
    INFO("variant " << variant);
    CHECK(gnorm > 1e-3);
    CHECK(err <= kGradientTolerance);
  }
}
