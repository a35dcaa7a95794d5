// The online (per-sample) trainer: sensitivities, prediction before update, adaptation.

#include <catch2/catch.hpp>
#include <cmath>

#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/online_trainer.hpp"
#include "anemone/analysis/random.hpp"
#include "anemone/schema/error.hpp"
#include "engine_fixtures.hpp"

using namespace anemone::analysis;

namespace {

constexpr double kSensitivityTolerance = 1e-6;  // relative, central differences with h = 1e-6

DynamicNetwork random_network(Random& random, std::vector<int> hidden, int P, int Q, int inputs = 2,
                              int outputs = 2) {
  ArchitectureOptions arch;
  arch.inputs = inputs;
  arch.outputs = outputs;
  arch.hidden = std::move(hidden);
  arch.P = P;
  arch.Q = Q;
  arch.output_activation = Activation::Tanh;
  DynamicNetwork net(make_network_spec(arch));
  net.initialize(random);
  Vector v = net.parameters();
  for (std::size_t l = 0; l < net.layers().size(); ++l) {
    const auto& o = net.offsets(static_cast<int>(l));
    for (Index i = o.c; i < o.B; ++i) v[i] = 0.3 * random.normal();
    for (Index i = o.theta; i < o.g; ++i) v[i] = 0.8 * random.normal();
  }
  net.set_parameters(v);
  return net;
}

Matrix noise(Random& random, Index T, Index n) {
  Matrix m(T, n);
  for (Index k = 0; k < T; ++k)
    for (Index i = 0; i < n; ++i) m(k, i) = random.normal();
  return m;
}

// max over time of || S(k) - S_fd(k) || / max(||S||, ||S_fd||), S the n_y x params Jacobian of
// a single-layer network's output.
double sensitivity_error(OnlineVariant variant) {
  Random random(31);
  DynamicNetwork net = random_network(random, {}, 3, 2);
  const Index T = 40;
  const Matrix u = noise(random, T, 2);
  OnlineOptions opt;
  opt.variant = variant;
  opt.eta = 0.0;
  OnlineTrainer trainer(net, opt);
  std::vector<Matrix> S;
  for (Index k = 0; k < T; ++k) {
    trainer.predict(u.row(k).transpose());
    S.push_back(trainer.output_sensitivities());
  }
  const Vector v = net.parameters();
  std::vector<Matrix> fd(static_cast<std::size_t>(T), Matrix::Zero(2, v.size()));
  const double h = 1e-6;
  for (Index i = 0; i < v.size(); ++i) {
    DynamicNetwork plus = net, minus = net;
    Vector vp = v, vm = v;
    vp[i] += h;
    vm[i] -= h;
    plus.set_parameters(vp);
    minus.set_parameters(vm);
    const Matrix d = (plus.simulate(u) - minus.simulate(u)) / (2 * h);
    for (Index k = 0; k < T; ++k) fd[static_cast<std::size_t>(k)].col(i) = d.row(k).transpose();
  }
  double worst = 0.0;
  for (Index k = 1; k < T; ++k) {
    const Matrix& a = S[static_cast<std::size_t>(k)];
    const Matrix& b = fd[static_cast<std::size_t>(k)];
    worst = std::max(worst, (a - b).norm() / std::max(a.norm(), b.norm()));
  }
  return worst;
}

}  // namespace

TEST_CASE("the recursive sensitivities equal the exact derivative of a neuron's output",
          "[analysis][online]") {
  CHECK(sensitivity_error(OnlineVariant::Recursive) <= kSensitivityTolerance);
  // The truncated variant (the paper's) drops the recursive terms of eqs. 12 and 13, which the
  // comparison must detect.
  CHECK(sensitivity_error(OnlineVariant::Truncated) > 1e-2);
}

TEST_CASE("without adaptation the online trainer reproduces the network's free run",
          "[analysis][online]") {
  Random random(32);
  DynamicNetwork net = random_network(random, {5, 3}, 2, 1);
  const Matrix u = noise(random, 60, 2);
  const Matrix expected = net.simulate(u);
  OnlineTrainer trainer(net, OnlineOptions{OnlineVariant::Recursive, 0.0});
  const Matrix y = trainer.run(u, noise(random, 60, 2));
  CHECK((y - expected).cwiseAbs().maxCoeff() <= 1e-13);
}

TEST_CASE("each output is the prediction made before the sample's update", "[analysis][online]") {
  Random random(33);
  DynamicNetwork net = random_network(random, {4}, 2, 2);
  const DynamicNetwork before = net;
  const Matrix u = noise(random, 2, 2);
  OnlineTrainer trainer(net, OnlineOptions{OnlineVariant::Truncated, 0.05});
  const Vector y0 = trainer.step(u.row(0).transpose(), Vector::Constant(2, 0.7));
  CHECK((y0.transpose() - before.simulate(u.topRows(1))).cwiseAbs().maxCoeff() <= 1e-15);
  CHECK(net.parameters() != before.parameters());
  // A missing measurement (NaN) predicts without updating.
  const Vector after_one = net.parameters();
  trainer.step(u.row(1).transpose(), Vector::Constant(2, std::nan("")));
  CHECK(net.parameters() == after_one);
  CHECK(trainer.skipped_updates() == 1);
}

TEST_CASE("both online variants reduce the simulation error of a simulated system",
          "[analysis][online]") {
  Random data_random(34);
  const auto train = anemone::test::simulated_system(data_random, 1, 6000);
  const auto test = anemone::test::simulated_system(data_random, 1, 1500);
  for (OnlineVariant variant : {OnlineVariant::Truncated, OnlineVariant::Recursive}) {
    INFO(to_string(variant));
    Random random(35);
    ArchitectureOptions arch;
    arch.inputs = 2;
    arch.outputs = 2;
    arch.hidden = {6};
    arch.P = 2;
    arch.Q = 2;
    DynamicNetwork net(make_network_spec(arch));
    net.initialize(random);
    const double before = sequence_loss(net, test, 50, 0);
    OnlineTrainer trainer(net, OnlineOptions{variant, 0.01});
    const Matrix predictions = trainer.run(train[0].inputs, train[0].outputs);
    const double after = sequence_loss(net, test, 50, 0);
    // The prediction error late in the run is also well below the early one.
    const auto err = (predictions - train[0].outputs).rowwise().squaredNorm();
    const double early = err.head(1000).mean(), late = err.tail(1000).mean();
    CHECK(after < 0.5 * before);
    CHECK(late < 0.5 * early);
    CHECK(net.max_pole_modulus() < 1.0);
  }
}

TEST_CASE("online options are validated", "[analysis][online]") {
  CHECK_THROWS_AS(OnlineOptions({OnlineVariant::Recursive, -1.0}).validate(), anemone::Error);
  CHECK_THROWS_AS(parse_online_variant("exact"), anemone::Error);
  CHECK(parse_online_variant("truncated") == OnlineVariant::Truncated);
}
