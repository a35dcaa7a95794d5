// The dynamic network's forward pass, parametrization and state handling.

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <string>

#include "anemone/analysis/network.hpp"
#include "anemone/analysis/random.hpp"
#include "anemone/schema/error.hpp"

using namespace anemone::analysis;

namespace {

Matrix random_inputs(Random& random, Index T, Index n) {
  Matrix u(T, n);
  for (Index k = 0; k < T; ++k)
    for (Index i = 0; i < n; ++i) u(k, i) = random.normal();
  return u;
}

// Direct scalar evaluation of eqs. 1-3, neuron by neuron, as an independent oracle.
Matrix reference_forward(const DynamicNetwork& net, const Matrix& u) {
  Matrix x = u;
  for (const Layer& L : net.layers()) {
    const Index T = x.rows(), n = L.spec.neurons, P = L.spec.P, Q = L.spec.Q;
    Matrix phi = Matrix::Zero(T, n), gamma = Matrix::Zero(T, n), y(T, n);
    for (Index k = 0; k < T; ++k) {
      for (Index j = 0; j < n; ++j) {
        double s = L.spec.bias ? L.c[j] : 0.0;
        if (L.spec.single_input) {
          s += L.W(j, 0) * x(k, j);
        } else {
          for (Index i = 0; i < x.cols(); ++i) s += L.W(j, i) * x(k, i);
        }
        phi(k, j) = s;
        double gk = 0.0;
        for (Index q = 0; q <= Q; ++q)
          if (k - q >= 0) gk += L.B(j, q) * phi(k - q, j);
        for (Index p = 1; p <= P; ++p)
          if (k - p >= 0) gk -= L.A(j, p - 1) * gamma(k - p, j);
        gamma(k, j) = gk;
        const double z = L.g[j] * gk;
        y(k, j) = L.spec.activation == Activation::Tanh ? std::tanh(z) : z;
      }
    }
    x = y;
  }
  return x;
}

}  // namespace

TEST_CASE("the layer-vectorized forward pass equals a neuron-by-neuron evaluation of eqs. 1-3",
          "[analysis][network]") {
  Random random(7);
  ArchitectureOptions arch;
  arch.inputs = 3;
  arch.outputs = 2;
  arch.hidden = {5, 4};
  arch.input_layer = InputLayer::Dynamic;
  arch.P = 3;
  arch.Q = 1;
  DynamicNetwork net(make_network_spec(arch));
  net.initialize(random);
  const Matrix u = random_inputs(random, 50, 3);
  const Matrix y = net.simulate(u);
  const Matrix expected = reference_forward(net, u);
  REQUIRE(y.rows() == 50);
  REQUIRE(y.cols() == 2);
  CHECK((y - expected).cwiseAbs().maxCoeff() <= 1e-13);
}

TEST_CASE("layers wider than one 8-neuron block and with more than 8 inputs match the oracle",
          "[analysis][network]") {
  // Multi-block layers (13, 17 neurons), inputs in 4-way partial sums and 8-input tiles with a
  // remainder (11 inputs, then 13 and 17), a single-input layer of 11, every compiled order
  // specialization and the runtime path.
  for (auto [P, Q] :
       {std::pair{2, 2}, std::pair{1, 1}, std::pair{0, 0}, std::pair{3, 3}, std::pair{4, 2}}) {
    Random random(40 + P + Q);
    ArchitectureOptions arch;
    arch.inputs = 11;
    arch.outputs = 3;
    arch.hidden = {13, 17};
    arch.input_layer = InputLayer::Dynamic;
    arch.P = P;
    arch.Q = Q;
    arch.output_activation = Activation::Tanh;
    DynamicNetwork net(make_network_spec(arch));
    net.initialize(random);
    const Matrix u = random_inputs(random, 40, 11);
    INFO("P=" << P << " Q=" << Q);
    CHECK((net.simulate(u) - reference_forward(net, u)).cwiseAbs().maxCoeff() <= 1e-12);
  }
}

TEST_CASE("a run split in two calls with a carried state equals one call over the whole run",
          "[analysis][network]") {
  Random random(3);
  for (int P : {0, 1, 3}) {
    for (int Q : {0, 2, 4}) {
      ArchitectureOptions arch;
      arch.inputs = 2;
      arch.outputs = 1;
      arch.hidden = {4};
      arch.P = P;
      arch.Q = Q;
      DynamicNetwork net(make_network_spec(arch));
      net.initialize(random);
      const Matrix u = random_inputs(random, 40, 2);
      const Matrix whole = net.simulate(u);
      NetworkState state = net.zero_state();
      // A first piece shorter than the orders exercises histories that reach into the state.
      const Matrix a = net.simulate(u.topRows(2), &state);
      const Matrix b = net.simulate(u.middleRows(2, 17), &state);
      const Matrix c = net.simulate(u.bottomRows(21), &state);
      Matrix joined(40, 1);
      joined << a, b, c;
      // Equal to rounding: W X is one matrix product per call, whose kernel (and so its
      // summation order) Eigen picks by size.
      CHECK((joined - whole).cwiseAbs().maxCoeff() <= 1e-14);
    }
  }
}

TEST_CASE("parameters round-trip through the flat vector", "[analysis][network]") {
  Random random(11);
  ArchitectureOptions arch;
  arch.hidden = {6};
  arch.input_layer = InputLayer::Dynamic;
  DynamicNetwork net(make_network_spec(arch));
  net.initialize(random);
  const Vector v = net.parameters();
  DynamicNetwork other(net.spec());
  other.set_parameters(v);
  CHECK(other.parameters() == v);
  const Matrix u = random_inputs(random, 20, arch.inputs);
  CHECK(other.simulate(u) == net.simulate(u));
  CHECK_THROWS_AS(other.set_parameters(Vector::Zero(v.size() + 1)), anemone::Error);
}

TEST_CASE("any theta gives poles strictly inside the unit circle", "[analysis][network]") {
  Random random(5);
  for (int P = 1; P <= 6; ++P) {
    for (int trial = 0; trial < 200; ++trial) {
      Vector theta(P), a(P), back(P);
      for (int p = 0; p < P; ++p) theta[p] = random.uniform(-4.0, 4.0);
      theta_to_a(theta, a);
      for (const auto& z : polynomial_roots(a)) CHECK(std::abs(z) < 1.0);
      CHECK(a_to_theta(a, back));
      Vector a2(P);
      theta_to_a(back, a2);
      CHECK((a2 - a).cwiseAbs().maxCoeff() <= 1e-12);
      // Saturated theta (tanh rounds to +-1: every root of the step-up polynomial on the unit
      // circle) still gives poles inside, by the radius scaling. Companion eigenvalues certify
      // it up to triple roots (their error grows like eps^(1/multiplicity)).
      for (int p = 0; p < P; ++p) theta[p] = random.uniform(-40.0, 40.0);
      theta_to_a(theta, a);
      if (P <= 3) {
        for (const auto& z : polynomial_roots(a)) CHECK(std::abs(z) < 1.0);
      }
    }
  }
}

TEST_CASE("set_raw_a reproduces a stable denominator and rejects an unstable one",
          "[analysis][network]") {
  NetworkSpec spec;
  spec.inputs = 1;
  spec.layers = {LayerSpec{2, 3, 1, Activation::Tanh, false, false}};
  DynamicNetwork net(spec);
  Matrix a(2, 3);
  // (z - 0.9)(z^2 + 0.5 z + 0.3) and (z + 0.2)^3
  a << 0.5 - 0.9, 0.3 - 0.45, -0.27, 0.6, 0.12, 0.008;
  net.set_raw_a(0, a);
  CHECK((net.raw_a(0) - a).cwiseAbs().maxCoeff() <= 1e-14);
  CHECK(net.max_pole_modulus() == Approx(0.9).epsilon(1e-12));
  Vector theta(3), again(3);
  theta << 0.3, -1.0, 2.0;
  theta_to_a(theta, again);
  Matrix c = a;
  c.row(0) = again.transpose();
  net.set_raw_a(0, c);
  CHECK((net.layers()[0].theta.row(0).transpose() - theta).cwiseAbs().maxCoeff() <= 1e-13);
  Matrix unstable = a;
  unstable.row(1) << -2.1, 1.1, 0.0;  // z (z - 1) (z - 1.1)
  CHECK_THROWS_AS(net.set_raw_a(0, unstable), anemone::Error);
}

TEST_CASE("a static network (P = Q = 0) is a feed-forward perceptron", "[analysis][network]") {
  NetworkSpec spec;
  spec.inputs = 2;
  spec.layers = {LayerSpec{3, 0, 0, Activation::Tanh, true, false},
                 LayerSpec{1, 0, 0, Activation::Identity, false, false}};
  DynamicNetwork net(spec);
  Random random(2);
  net.initialize(random);
  Matrix u = random_inputs(random, 10, 2);
  const Matrix y = net.simulate(u);
  const Layer& L0 = net.layers()[0];
  const Layer& L1 = net.layers()[1];
  for (Index k = 0; k < 10; ++k) {
    const Vector h =
        (L0.g.array() * L0.B.col(0).array() * (L0.W * u.row(k).transpose() + L0.c).array()).tanh();
    const double expected = L1.g[0] * L1.B(0, 0) * (L1.W.row(0).dot(h));
    CHECK(y(k, 0) == Approx(expected).epsilon(1e-14));
  }
}

TEST_CASE("invalid architectures are refused with a message naming the layer",
          "[analysis][network]") {
  NetworkSpec spec;
  spec.inputs = 3;
  CHECK_THROWS_WITH(spec.validate(), Catch::Contains("at least one layer"));
  spec.layers = {LayerSpec{2, 1, 1, Activation::Tanh, true, true}};
  CHECK_THROWS_WITH(spec.validate(), Catch::Contains("layer 0") && Catch::Contains("single-input"));
  spec.layers = {LayerSpec{2, -1, 1, Activation::Tanh, true, false}};
  CHECK_THROWS_WITH(spec.validate(), Catch::Contains("orders must be from 0 to 100"));
  spec.layers = {LayerSpec{2, kMaxFilterOrder + 1, 1, Activation::Tanh, true, false}};
  CHECK_THROWS_WITH(spec.validate(), Catch::Contains("(got P=101, Q=1)"));
  CHECK_THROWS_AS(parse_activation("relu"), anemone::Error);
  CHECK(parse_input_layer("dynamic") == InputLayer::Dynamic);
}

TEST_CASE("the same seed gives the same initial parameters bit for bit", "[analysis][network]") {
  ArchitectureOptions arch;
  DynamicNetwork a(make_network_spec(arch)), b(make_network_spec(arch)), c(make_network_spec(arch));
  Random ra(42), rb(42), rc(43);
  a.initialize(ra);
  b.initialize(rb);
  c.initialize(rc);
  CHECK(a.parameters() == b.parameters());
  CHECK(a.parameters() != c.parameters());
}

TEST_CASE("the generator state resumes the same sequence", "[analysis][random]") {
  Random r(9);
  for (int i = 0; i < 10; ++i) r.normal();
  const std::string saved = r.state();
  const double x1 = r.normal(), x2 = r.uniform();
  Random other(1);
  other.set_state(saved);
  CHECK(other.normal() == x1);
  CHECK(other.uniform() == x2);
  CHECK_THROWS_AS(other.set_state("not a state"), anemone::Error);
}

TEST_CASE("a long free run computed in blocks equals the single-pass run of the loss",
          "[analysis][network]") {
  Random random(12);
  ArchitectureOptions arch;
  arch.hidden = {8};
  DynamicNetwork net(make_network_spec(arch));
  net.initialize(random);
  const Matrix u = random_inputs(random, 5000, arch.inputs);  // more than one 2048-sample block
  Workspace ws;
  Matrix single;
  net.loss_and_gradient(u, Matrix::Zero(5000, arch.outputs), LossSpec{}, ws, nullptr,
                        Coordinates::Theta, nullptr, nullptr, &single);
  NetworkState state = net.zero_state();
  const Matrix blocked = net.simulate(u, &state);
  CHECK((blocked - single).cwiseAbs().maxCoeff() <= 1e-12);
  // The carried state is the single pass's final state: one more step agrees too.
  const Matrix next = net.simulate(u.topRows(1), &state);
  Matrix longer(5001, arch.inputs);
  longer << u, u.topRows(1);
  CHECK((next.row(0) - net.simulate(longer).row(5000)).cwiseAbs().maxCoeff() <= 1e-12);
}

TEST_CASE("ANEMONE_SIMD=generic selects the portable kernels, otherwise the CPU decides",
          "[analysis][network]") {
#if defined(__aarch64__)
  // The generic build alone, named apart from x86-64's: the two round differently.
  REQUIRE(kernel_build() == "generic-arm64");
#else
  const char* forced = std::getenv("ANEMONE_SIMD");
  if (forced && std::string(forced) == "generic") {
    REQUIRE(kernel_build() == "generic");
  } else {
    REQUIRE(kernel_build() == (__builtin_cpu_supports("avx512f") ? "avx512" : "generic"));
  }
#endif
}

TEST_CASE("an empty input gives an empty output and leaves a carried state as it was",
          "[analysis][network]") {
  Random random(9);
  DynamicNetwork net(make_network_spec(ArchitectureOptions{}));
  net.initialize(random);
  NetworkState state = net.zero_state();
  net.simulate(Matrix::Constant(7, 3, 0.5), &state);
  const NetworkState before = state;
  const Matrix out = net.simulate(Matrix(0, 3), &state);
  CHECK(out.rows() == 0);
  CHECK(out.cols() == 2);
  for (std::size_t l = 0; l < state.layers.size(); ++l) {
    CHECK(state.layers[l].phi == before.layers[l].phi);
    CHECK(state.layers[l].gamma == before.layers[l].gamma);
  }
}
