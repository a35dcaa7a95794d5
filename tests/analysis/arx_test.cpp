// ARX baseline: exact recovery, AIC order selection, free-run simulation, use in the protocol.

#include "anemone/analysis/arx.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "anemone/analysis/evaluation.hpp"
#include "anemone/schema/error.hpp"

namespace aa = anemone::analysis;
using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

namespace {

constexpr double kRecoveryTolerance = 1e-9;  // noiseless data: least squares is exact

double uniform(std::mt19937_64& gen) {
  return static_cast<double>(gen() >> 11) * 0x1.0p-53 * 2.0 - 1.0;
}

// Box-Muller on the fully specified mt19937_64, so noise is the same on every platform.
double gaussian(std::mt19937_64& gen) {
  const double u1 = (static_cast<double>(gen() >> 11) + 1.0) * 0x1.0p-53;
  const double u2 = static_cast<double>(gen() >> 11) * 0x1.0p-53;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

// A true ARX equation with two inputs.
struct TrueChannel {
  aa::ArxOrders orders;
  Eigen::VectorXd a;
  Eigen::MatrixXd b;  // 2 x nb
  double c;
};

TrueChannel channel0() {
  // Poles of z^2 - 1.5 z + 0.7: |z| = sqrt(0.7).
  TrueChannel t{{2, 2, 1}, Eigen::Vector2d(-1.5, 0.7), Eigen::MatrixXd(2, 2), 0.2};
  t.b << 0.5, 0.25, -0.3, 0.1;
  return t;
}

TrueChannel channel1() {
  TrueChannel t{{1, 1, 0}, Eigen::VectorXd::Constant(1, -0.9), Eigen::MatrixXd(2, 1), -0.1};
  t.b << 1.0, 0.5;
  return t;
}

// One segment: random inputs, outputs from the true equations with an unseen past before the
// segment (so no row crossing into another segment could fit), plus equation noise e(k).
void simulate_segment(const std::vector<TrueChannel>& truth, Eigen::Index n, double noise,
                      std::mt19937_64& gen, Eigen::MatrixXd& u, Eigen::MatrixXd& y) {
  const Eigen::Index pre = 50;  // discarded start-up, different in every segment
  Eigen::MatrixXd uu(n + pre, 2), yy = Eigen::MatrixXd::Zero(n + pre, truth.size());
  for (Eigen::Index k = 0; k < n + pre; ++k) {
    uu(k, 0) = uniform(gen);
    uu(k, 1) = uniform(gen) > 0.0 ? 1.0 : -1.0;
  }
  for (std::size_t c = 0; c < truth.size(); ++c) {
    const TrueChannel& t = truth[c];
    const auto col = static_cast<Eigen::Index>(c);
    for (Eigen::Index k = 0; k < n + pre; ++k) {
      double v = t.c + noise * gaussian(gen);
      for (int i = 1; i <= t.orders.na; ++i) v -= t.a(i - 1) * (k - i >= 0 ? yy(k - i, col) : 0.0);
      for (Eigen::Index j = 0; j < 2; ++j) {
        for (int i = 0; i < t.orders.nb; ++i) {
          const Eigen::Index at = k - t.orders.nk - i;
          v += t.b(j, i) * (at >= 0 ? uu(at, j) : 0.0);
        }
      }
      yy(k, col) = v;
    }
  }
  u = uu.bottomRows(n);
  y = yy.bottomRows(n);
}

struct Data {
  std::vector<Eigen::MatrixXd> u, y;
};

Data make_data(const std::vector<TrueChannel>& truth, int segments, Eigen::Index n, double noise,
               std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  Data d;
  for (int s = 0; s < segments; ++s) {
    Eigen::MatrixXd u, y;
    simulate_segment(truth, n, noise, gen, u, y);
    d.u.push_back(u);
    d.y.push_back(y);
  }
  return d;
}

// The chosen orders span the true lags (no missing term).
bool contains(const aa::ArxOrders& chosen, const aa::ArxOrders& truth) {
  return chosen.na >= truth.na && chosen.nk <= truth.nk &&
         chosen.nk + chosen.nb >= truth.nk + truth.nb;
}

}  // namespace

TEST_CASE("least squares recovers the exact coefficients of a noiseless ARX system",
          "[analysis][arx]") {
  const std::vector<TrueChannel> truth = {channel0(), channel1()};
  const Data d = make_data(truth, 3, 200, 0.0, 1);
  const aa::ArxModel m =
      aa::fit_arx(d.u, d.y, std::vector<aa::ArxOrders>{truth[0].orders, truth[1].orders});
  REQUIRE(m.channels.size() == 2);
  for (std::size_t c = 0; c < 2; ++c) {
    const aa::ArxChannel& ch = m.channels[c];
    CHECK(ch.orders == truth[c].orders);
    CHECK((ch.a - truth[c].a).cwiseAbs().maxCoeff() < kRecoveryTolerance);
    CHECK((ch.b - truth[c].b).cwiseAbs().maxCoeff() < kRecoveryTolerance);
    CHECK_THAT(ch.c, WithinAbs(truth[c].c, kRecoveryTolerance));
    CHECK(ch.loss < 1e-20);
  }
  // Rows per segment: 200 - max(na, nk + nb - 1) for channel 0, i.e. 198.
  CHECK(m.channels[0].rows == 3 * 198);
  CHECK_THAT(m.channels[0].max_pole, WithinRel(std::sqrt(0.7), 1e-9));
}

TEST_CASE("a regression row never spans two training segments", "[analysis][arx]") {
  // Glued into one segment the same data no longer satisfy the equation at the joins.
  const std::vector<TrueChannel> truth = {channel0()};
  const Data d = make_data(truth, 3, 100, 0.0, 2);
  Eigen::MatrixXd u(300, 2), y(300, 1);
  u << d.u[0], d.u[1], d.u[2];
  y << d.y[0], d.y[1], d.y[2];
  const aa::ArxChannel split = aa::fit_arx_channel(d.u, d.y, 0, truth[0].orders);
  const aa::ArxChannel glued = aa::fit_arx_channel({u}, {y}, 0, truth[0].orders);
  CHECK(split.loss < 1e-20);
  CHECK(glued.loss > 1e-6);
}

TEST_CASE("AIC chooses the true orders and never a model missing a true term",
          "[analysis][arx][aic]") {
  // With equation noise the one-step loss of every model that contains the truth is about the
  // noise variance; AIC's 2d/N penalty picks the smallest of them in most realizations. AIC is
  // not consistent: each extra parameter passes with probability P(chi2_1 > 2) ~ 0.16, and the
  // grid offers many larger models, so a share of realizations overfit by design (27 of 40
  // exact here, the misses mostly one extra output lag). Underfitting must never happen.
  const std::vector<TrueChannel> truth = {channel0(), channel1()};
  int exact = 0, trials = 0;
  for (std::uint64_t seed = 100; seed < 120; ++seed) {
    const Data d = make_data(truth, 3, 400, 0.05, seed);
    const aa::ArxModel m = aa::fit_arx(d.u, d.y);
    for (std::size_t c = 0; c < 2; ++c) {
      ++trials;
      const aa::ArxOrders& chosen = m.channels[c].orders;
      CHECK(contains(chosen, truth[c].orders));
      if (chosen == truth[c].orders) ++exact;
      CHECK(m.candidates[c].size() == 4 * 4 * 2);
      CHECK(m.channels[c].max_pole < 1.0);
    }
  }
  INFO("true orders chosen in " << exact << " of " << trials);
  CHECK(exact * 2 > trials);
}

TEST_CASE("on noiseless data AIC never chooses an order smaller than the truth",
          "[analysis][arx][aic]") {
  const std::vector<TrueChannel> truth = {channel0()};
  const Data d = make_data(truth, 2, 300, 0.0, 5);
  const aa::ArxModel m = aa::fit_arx(d.u, d.y);
  CHECK(contains(m.channels[0].orders, truth[0].orders));
  CHECK(m.channels[0].loss < 1e-20);
}

TEST_CASE("free-run simulation uses its own past outputs, never the measured ones",
          "[analysis][arx][simulation]") {
  const std::vector<TrueChannel> truth = {channel0(), channel1()};
  const Data train = make_data(truth, 2, 200, 0.0, 3);
  const Data test = make_data(truth, 1, 150, 0.0, 4);
  const aa::ArxModel m =
      aa::fit_arx(train.u, train.y, std::vector<aa::ArxOrders>{truth[0].orders, truth[1].orders});
  // Only the first n0 measured values (2 for channel 0, 1 for channel 1) may be read.
  Eigen::MatrixXd measured = Eigen::MatrixXd::Constant(150, 2, 1e6);
  measured.block(0, 0, 2, 1) = test.y[0].block(0, 0, 2, 1);
  measured(0, 1) = test.y[0](0, 1);
  const Eigen::MatrixXd sim = aa::simulate_arx(m, test.u[0], measured);
  CHECK((sim - test.y[0]).cwiseAbs().maxCoeff() < 1e-8);
  CHECK(sim(1, 1) != measured(1, 1));
}

namespace {

// y(k) = 0.5 y(k-1) + 2 u(k-1) + 1: one output, one input, na = nb = nk = 1.
aa::ArxModel hand_model() {
  aa::ArxModel m;
  m.inputs = 1;
  aa::ArxChannel ch;
  ch.orders = {1, 1, 1};
  ch.a = Eigen::VectorXd::Constant(1, -0.5);
  ch.b = Eigen::MatrixXd::Constant(1, 1, 2.0);
  ch.c = 1.0;
  m.channels.push_back(ch);
  return m;
}

}  // namespace

TEST_CASE("free-run simulation of a fitted model follows the same recursion by hand",
          "[analysis][arx][simulation]") {
  const aa::ArxModel m = hand_model();
  Eigen::MatrixXd u(4, 1), y(4, 1);
  u << 1, 2, 3, 4;
  y << 10, 0, 0, 0;
  // y(k) = 0.5 y(k-1) + 2 u(k-1) + 1 from y(0) = 10: 10, 8, 9, 11.5.
  const Eigen::MatrixXd sim = aa::simulate_arx(m, u, y);
  CHECK(sim(0, 0) == 10.0);
  CHECK(sim(1, 0) == 8.0);
  CHECK(sim(2, 0) == 9.0);
  CHECK(sim(3, 0) == 11.5);
}

TEST_CASE("the ARX baseline is simulated and anchored by the evaluation protocol",
          "[analysis][arx][evaluation]") {
  const std::vector<TrueChannel> truth = {channel0(), channel1()};
  const Data train = make_data(truth, 3, 300, 0.0, 8);
  const Data test = make_data(truth, 2, 120, 0.0, 9);
  const aa::BaselineModels baselines = aa::fit_baselines(train.u, train.y);
  aa::EvaluationInput in;
  in.outputs = {{"depth", "m", false}, {"heading", "deg", true}};
  in.input_names = {"tau_x", "tau_N"};
  in.inputs = test.u;
  in.measured = test.y;
  in.model = {Eigen::MatrixXd::Zero(120, 2), Eigen::MatrixXd::Zero(120, 2)};
  aa::EvaluationOptions opt;
  opt.protocol.rate_hz = 10.0;
  opt.protocol.horizon_s = 2.0;
  opt.protocol.warmup_s = 1.0;
  const aa::EvaluationReport r = aa::evaluate(in, baselines, opt);
  REQUIRE(r.baselines.size() == 3);
  CHECK(r.baselines[2].name == "arx");
  CHECK(r.arx_orders.size() == 2);
  for (const aa::OutputReport& o : r.baselines[2].outputs) CHECK(o.metrics.rmse < 1e-7);
  // A constant-zero model anchored per window is exactly hold.
  for (std::size_t c = 0; c < 2; ++c) {
    CHECK_THAT(r.outputs[c].metrics.rmse, WithinRel(r.baselines[0].outputs[c].metrics.rmse, 1e-12));
  }
}

TEST_CASE("unstable least-squares poles are mirrored into the unit circle",
          "[analysis][arx][stability]") {
  // A complex pair of radius 1.05 at +-0.4 rad: z^2 - 2 r cos(0.4) z + r^2.
  const double r = 1.05, theta = 0.4;
  TrueChannel t{
      {2, 1, 1}, Eigen::Vector2d(-2.0 * r * std::cos(theta), r * r), Eigen::MatrixXd(2, 1), 0.0};
  t.b << 1.0, 0.5;
  const Data d = make_data({t}, 2, 80, 0.0, 12);
  const aa::ArxChannel raw = aa::fit_arx_channel(d.u, d.y, 0, t.orders, 0, false);
  CHECK_FALSE(raw.stabilized);
  CHECK_THAT(raw.max_pole, WithinRel(r, 1e-9));
  const aa::ArxChannel fixed = aa::fit_arx_channel(d.u, d.y, 0, t.orders, 0, true);
  CHECK(fixed.stabilized);
  CHECK_THAT(fixed.max_pole, WithinRel(1.0 / r, 1e-9));
  // Same angle, radius 1 / r.
  CHECK_THAT(fixed.a(0), WithinRel(-2.0 / r * std::cos(theta), 1e-9));
  CHECK_THAT(fixed.a(1), WithinRel(1.0 / (r * r), 1e-9));
  CHECK(fixed.loss > raw.loss);  // the refit cannot explain unstable data exactly
  // A stable fit is left alone.
  const Data stable = make_data({channel0()}, 2, 80, 0.0, 13);
  CHECK_FALSE(aa::fit_arx_channel(stable.u, stable.y, 0, channel0().orders).stabilized);
}

TEST_CASE("ARX refuses training segments too short for its orders", "[analysis][arx]") {
  const std::vector<Eigen::MatrixXd> u = {Eigen::MatrixXd::Zero(3, 1)};
  const std::vector<Eigen::MatrixXd> y = {Eigen::MatrixXd::Zero(3, 1)};
  CHECK_THROWS_AS(aa::fit_arx(u, y), anemone::Error);
  aa::ArxOptions bad;
  bad.na_max = 0;
  CHECK_THROWS_AS(bad.validate(), anemone::Error);
}

TEST_CASE("under the disturbance predictor ARX predicts each window from the measured past",
          "[analysis][arx][evaluation][disturbance]") {
  const aa::ArxModel m = hand_model();
  Eigen::MatrixXd u(6, 1), y(6, 1);
  u << 1, 2, 3, 4, 5, 6;
  y << 10, 0, 0, 20, 0, 0;
  // h = 3: window [0,3) from y(0) = 10: 10, 8, 9; window [3,6) from the measured y(3) = 20:
  // 20, 0.5 * 20 + 2 * 4 + 1 = 19, 0.5 * 19 + 2 * 5 + 1 = 20.5.
  const Eigen::MatrixXd p = aa::predict_arx_windows(m, u, y, 3);
  const double expected[] = {10, 8, 9, 20, 19, 20.5};
  for (Eigen::Index k = 0; k < 6; ++k) CHECK(p(k, 0) == expected[k]);
  // The first window is the free run; h <= 0 is the free run.
  CHECK(aa::predict_arx_windows(m, u, y, 0) == aa::simulate_arx(m, u, y));
  // In evaluate(): the arx baseline is this predictor, hold is unchanged, under disturbance.
  aa::BaselineModels baselines;
  baselines.arx = m;
  aa::EvaluationInput in;
  in.outputs = {{"y", "", false}};
  in.input_names = {"u"};
  in.inputs = {u};
  in.measured = {y};
  in.model = {Eigen::MatrixXd::Zero(6, 1)};
  aa::EvaluationOptions opt;
  opt.protocol.rate_hz = 1.0;
  opt.protocol.horizon_s = 3.0;
  opt.residual_tests = false;
  const aa::EvaluationReport anchored = aa::evaluate(in, baselines, opt);
  opt.protocol.predictor = aa::Predictor::Disturbance;
  const aa::EvaluationReport predicted = aa::evaluate(in, baselines, opt);
  REQUIRE(predicted.baselines.back().name == "arx");
  CHECK(predicted.predictor == aa::Predictor::Disturbance);
  CHECK(predicted.past_s == 3.0);
  // Errors of the k-step predictor: 0, 8, 9 | 0, 19, 20.5.
  const double rmse = std::sqrt((64.0 + 81.0 + 361.0 + 420.25) / 6.0);
  CHECK_THAT(predicted.baselines.back().outputs[0].metrics.rmse, WithinRel(rmse, 1e-12));
  CHECK(anchored.baselines.back().outputs[0].metrics.rmse !=
        predicted.baselines.back().outputs[0].metrics.rmse);
  CHECK(predicted.baselines[0].outputs[0].metrics.rmse ==
        anchored.baselines[0].outputs[0].metrics.rmse);
}
