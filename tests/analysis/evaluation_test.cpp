// The evaluation protocol: windows, anchoring, warm-up, baselines, flags, the JSON report.

#include "anemone/analysis/evaluation.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace aa = anemone::analysis;
using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

namespace {

constexpr double kExact = 1e-12;

// y(k) = k^2 for k = 0..n-1, one column.
Eigen::MatrixXd squares(Eigen::Index n) {
  Eigen::MatrixXd y(n, 1);
  for (Eigen::Index k = 0; k < n; ++k) y(k, 0) = static_cast<double>(k * k);
  return y;
}

Eigen::MatrixXd ramp(Eigen::Index n, double slope) {
  Eigen::MatrixXd y(n, 1);
  for (Eigen::Index k = 0; k < n; ++k) y(k, 0) = slope * static_cast<double>(k);
  return y;
}

}  // namespace

TEST_CASE("a segment of 10 samples with a horizon of 4 has windows [0,4) [4,8) [8,10)",
          "[analysis][evaluation]") {
  const std::vector<aa::HorizonWindow> w = aa::make_windows(10, 4);
  REQUIRE(w.size() == 3);
  CHECK(w[0] == aa::HorizonWindow{0, 4});
  CHECK(w[1] == aa::HorizonWindow{4, 8});
  CHECK(w[2] == aa::HorizonWindow{8, 10});
  CHECK(aa::make_windows(8, 4).size() == 2);
  CHECK(aa::make_windows(10, 0) == std::vector<aa::HorizonWindow>{{0, 10}});
  CHECK(aa::make_windows(0, 4).empty());
}

TEST_CASE("horizon and warm-up seconds become samples at the dataset rate",
          "[analysis][evaluation]") {
  aa::ProtocolOptions o;
  o.rate_hz = 20.0;
  o.horizon_s = 5.0;
  o.warmup_s = 2.0;
  CHECK(o.horizon_samples() == 100);
  CHECK(o.warmup_samples() == 40);
  o.horizon_s = aa::kInfiniteHorizon;
  CHECK(o.infinite());
  CHECK(o.horizon_samples() == 0);
  CHECK_NOTHROW(o.validate());
  o.horizon_s = 0.01;  // 0.2 samples
  CHECK_THROWS_AS(o.validate(), anemone::Error);
  o.horizon_s = -1.0;
  CHECK_THROWS_AS(o.validate(), anemone::Error);
  // Regression: 1e300 s overflowed the sample count and was called "less than one sample".
  o.horizon_s = 1e300;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("longer than any data"));
  o.horizon_s = 1.0;
  o.rate_hz = 0.0;
  CHECK_THROWS_AS(o.validate(), anemone::Error);
}

TEST_CASE("each window's output is anchored additively to the measured value at its start",
          "[analysis][evaluation]") {
  // y = k^2, model = 10 k; windows of 4: y_rep(k) = 10 k - 10 k0 + k0^2.
  const Eigen::MatrixXd y = squares(10);
  const Eigen::MatrixXd model = ramp(10, 10.0);
  const Eigen::MatrixXd rep = aa::anchor(y, model, 4);
  const double expected[10] = {0, 10, 20, 30, 16, 26, 36, 46, 64, 74};
  for (Eigen::Index k = 0; k < 10; ++k) CHECK(rep(k, 0) == expected[k]);
  // An infinite horizon reports the free run unchanged.
  CHECK(aa::anchor(y, model, 0) == model);
}

TEST_CASE("anchoring is per channel", "[analysis][evaluation]") {
  Eigen::MatrixXd y(3, 2), model(3, 2);
  y << 1, 100, 2, 200, 3, 300;
  model << 0, 0, 5, 7, 9, 9;
  const Eigen::MatrixXd rep = aa::anchor(y, model, 2);
  Eigen::MatrixXd expected(3, 2);
  expected << 1, 100, 6, 107, 3, 300;
  CHECK(rep == expected);
}

TEST_CASE("warm-up samples are masked at the start of each segment only",
          "[analysis][evaluation]") {
  const aa::SampleMask m = aa::evaluated_mask(10, 3);
  CHECK(m.count() == 7);
  CHECK_FALSE(m(0));
  CHECK_FALSE(m(2));
  CHECK(m(3));
  CHECK(aa::evaluated_mask(2, 3).count() == 0);
  CHECK(aa::evaluated_mask(4, 0).count() == 4);

  // Two segments, 2 Hz, 1.5 s warm-up = 3 samples each, horizon 2 s = 4 samples.
  aa::ProtocolOptions o;
  o.rate_hz = 2.0;
  o.horizon_s = 2.0;
  o.warmup_s = 1.5;
  const aa::ProtocolOutput out =
      aa::apply_protocol({squares(10), squares(5)}, {ramp(10, 10.0), ramp(5, 1.0)}, o);
  CHECK(out.windows == 3 + 2);
  CHECK(out.evaluated_samples == 7 + 2);
  CHECK(out.evaluated[1].count() == 2);
  // Warm-up samples still belong to windows: sample 1 of segment 0 is anchored at 0.
  CHECK(out.reported[0](1, 0) == 10.0);
}

TEST_CASE("metrics exclude the warm-up even when its errors are huge", "[analysis][evaluation]") {
  Eigen::MatrixXd y = squares(6);
  Eigen::MatrixXd model = y;
  model(0, 0) = 1e9;  // inside the warm-up
  model(1, 0) = -1e9;
  model(5, 0) += 2.0;  // the one evaluated error
  aa::EvaluationInput in;
  in.outputs = {{"depth", "m", false}};
  in.inputs = {Eigen::MatrixXd(6, 0)};
  in.measured = {y};
  in.model = {model};
  aa::EvaluationOptions opt;
  opt.protocol.rate_hz = 1.0;
  opt.protocol.warmup_s = 2.0;
  const aa::EvaluationReport r = aa::evaluate(in, {}, opt);
  CHECK(r.samples == 4);
  CHECK(r.total_samples == 6);
  CHECK_THAT(r.outputs[0].metrics.rmse, WithinRel(std::sqrt(4.0 / 4.0), kExact));
  CHECK(r.outputs[0].metrics.max_abs == 2.0);
}

TEST_CASE("hold repeats the measured value at each window start, or the segment start",
          "[analysis][evaluation][baselines]") {
  const Eigen::MatrixXd y = squares(10);
  const Eigen::MatrixXd held = aa::anchor(y, aa::hold_free_run(y), 4);
  const double expected[10] = {0, 0, 0, 0, 16, 16, 16, 16, 64, 64};
  for (Eigen::Index k = 0; k < 10; ++k) CHECK(held(k, 0) == expected[k]);
  const Eigen::MatrixXd whole = aa::anchor(y, aa::hold_free_run(y), 0);
  CHECK(whole.isConstant(0.0));
}

TEST_CASE("the training mean is a constant that is not anchored", "[analysis][baselines]") {
  Eigen::MatrixXd a(2, 2), b(2, 2);
  a << 1, 10, 3, 20;
  b << 5, 30, 7, 40;
  const Eigen::VectorXd mean = aa::training_mean({a, b});
  CHECK(mean(0) == 4.0);
  CHECK(mean(1) == 25.0);
  const std::vector<aa::BaselineRun> runs =
      aa::run_baselines({mean, std::nullopt}, {Eigen::MatrixXd(2, 0)}, {a});
  REQUIRE(runs.size() == 2);
  CHECK(runs[0].name == std::string("hold"));
  CHECK(runs[1].name == std::string("training_mean"));
  CHECK_FALSE(runs[1].anchored);
  aa::ProtocolOptions o;
  o.rate_hz = 1.0;
  o.horizon_s = 1.0;  // every sample its own window: anchoring would reproduce y exactly
  const aa::ProtocolOutput out = aa::apply_protocol({a}, runs[1].free_run, o, runs[1].anchored);
  CHECK(out.reported[0](1, 0) == 4.0);
  CHECK(out.reported[0](1, 1) == 25.0);
}

TEST_CASE("a model that loses to hold on one output is flagged on that output only",
          "[analysis][evaluation][flag]") {
  // Output 0: the model is exact. Output 1: y slowly varying, the model drifts far away.
  const Eigen::Index n = 20;
  Eigen::MatrixXd y(n, 2), model(n, 2);
  for (Eigen::Index k = 0; k < n; ++k) {
    const double t = static_cast<double>(k);
    y(k, 0) = std::sin(0.3 * t);
    y(k, 1) = 5.0 + 0.01 * t;
    model(k, 0) = y(k, 0);
    model(k, 1) = 5.0 + 2.0 * t;
  }
  aa::EvaluationInput in;
  in.outputs = {{"depth", "m", false}, {"heading", "deg", true}};
  in.input_names = {"tau_x"};
  in.inputs = {Eigen::MatrixXd::Zero(n, 1)};
  in.measured = {y};
  in.model = {model};
  aa::EvaluationOptions opt;
  opt.protocol.rate_hz = 1.0;
  opt.protocol.horizon_s = 5.0;
  aa::BaselineModels baselines;
  baselines.training_mean = Eigen::Vector2d(0.0, 5.1);
  const aa::EvaluationReport r = aa::evaluate(in, baselines, opt);
  REQUIRE(r.beaten_by.size() == 2);
  CHECK(r.beaten_by[0].empty());
  CHECK(r.beaten_by[1] == std::vector<std::string>{"hold", "training_mean"});
  CHECK(r.windows == 4);
  REQUIRE(r.baselines.size() == 2);
  CHECK(r.outputs[0].metrics.rmse == 0.0);

  // The JSON document carries the fields the CLI promises.
  const nlohmann::json j = nlohmann::json::parse(aa::report_to_json(r));
  CHECK(j["horizon_s"] == 5.0);
  CHECK(j["warmup_s"] == 0.0);
  CHECK(j["outputs"]["depth"]["rmse"] == 0.0);
  CHECK(j["outputs"]["heading"]["unit"] == "deg");
  CHECK(j["outputs"]["heading"].contains("fit_pct"));
  CHECK(j["outputs"]["heading"].contains("nrmse"));
  CHECK(j["outputs"]["heading"].contains("max_abs"));
  CHECK(j["baselines"]["hold"]["heading"]["rmse"].get<double>() ==
        r.baselines[0].outputs[1].metrics.rmse);
  CHECK(j["flags"]["heading"][0] == "hold");
  CHECK_FALSE(j["flags"].contains("depth"));
  CHECK(j["residuals"]["depth"]["cross"].contains("tau_x"));
}

TEST_CASE("an infinite horizon is written as a null horizon_s", "[analysis][evaluation]") {
  aa::EvaluationInput in;
  in.outputs = {{"level", "V", false}};
  in.inputs = {Eigen::MatrixXd(4, 0)};
  in.measured = {squares(4)};
  in.model = {squares(4)};
  aa::EvaluationOptions opt;
  opt.protocol.rate_hz = 0.25;
  const aa::EvaluationReport r = aa::evaluate(in, {}, opt);
  CHECK(r.windows == 1);
  const nlohmann::json j = nlohmann::json::parse(aa::report_to_json(r, -1));
  CHECK(j["horizon_s"].is_null());
  CHECK(j["outputs"]["level"]["fit_pct"] == 100.0);
}

TEST_CASE("a diverged model is flagged against every naive baseline", "[analysis][flag]") {
  aa::EvaluationReport r;
  r.outputs.push_back({{"depth", "m", false}, {}});
  r.outputs[0].metrics.rmse = std::numeric_limits<double>::quiet_NaN();
  aa::BaselineReport hold{"hold", true, {{{"depth", "m", false}, {}}}};
  hold.outputs[0].metrics.rmse = 3.0;
  aa::BaselineReport arx{"arx", true, {{{"depth", "m", false}, {}}}};
  arx.outputs[0].metrics.rmse = 0.1;
  r.baselines = {hold, arx};
  CHECK(aa::naive_baselines_beating(r) == std::vector<std::vector<std::string>>{{"hold"}});
}

TEST_CASE("mismatched model and measured shapes are reported, not read out of bounds",
          "[analysis][evaluation]") {
  aa::ProtocolOptions o;
  o.rate_hz = 1.0;
  CHECK_THROWS_AS(aa::apply_protocol({squares(5)}, {squares(4)}, o), anemone::Error);
  CHECK_THROWS_AS(aa::apply_protocol({squares(5)}, {}, o), anemone::Error);
}

TEST_CASE("the predictions CSV reads back to the same metrics bit for bit",
          "[analysis][evaluation][csv]") {
  const Eigen::Index n = 9;
  Eigen::MatrixXd y(n, 2), model(n, 2);
  for (Eigen::Index k = 0; k < n; ++k) {
    const double t = static_cast<double>(k);
    y(k, 0) = 0.1 * t + 1.0 / 3.0;
    y(k, 1) = 350.0 + 7.3 * t;  // crosses 360: errors wrap
    model(k, 0) = 0.11 * t;
    model(k, 1) = -9.0 + 7.0 * t;
  }
  aa::ProtocolOptions o;
  o.rate_hz = 4.0;
  o.horizon_s = 1.0;
  o.warmup_s = 0.5;
  const aa::ProtocolOutput p = aa::apply_protocol({y}, {model}, o);
  std::ostringstream csv;
  aa::write_predictions_csv(csv, {"depth", "heading"}, {3}, {12.5}, o.rate_hz, {y}, p);

  std::istringstream in(csv.str());
  std::string line;
  std::getline(in, line);
  CHECK(line == "segment,time_s,warmup,depth,depth_model,heading,heading_model");
  std::vector<double> ym, yr, hm, hr;
  int rows = 0, warm = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream fields(line);
    for (std::string x; std::getline(fields, x, ',');) f.push_back(x);
    REQUIRE(f.size() == 7);
    CHECK(f[0] == "3");
    CHECK(*anemone::parse_double(f[1]) == 12.5 + rows / 4.0);
    ++rows;
    if (f[2] == "1") {
      ++warm;
      continue;
    }
    ym.push_back(*anemone::parse_double(f[3]));
    yr.push_back(*anemone::parse_double(f[4]));
    hm.push_back(*anemone::parse_double(f[5]));
    hr.push_back(*anemone::parse_double(f[6]));
  }
  CHECK(rows == n);
  CHECK(warm == 2);
  const auto pooled = aa::pooled_metrics({y}, p.reported, p.evaluated, {false, true});
  const auto as_vec = [](const std::vector<double>& v) {
    return Eigen::VectorXd(
        Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())));
  };
  CHECK(aa::channel_metrics(as_vec(ym), as_vec(yr), false).rmse == pooled[0].rmse);
  CHECK(aa::channel_metrics(as_vec(hm), as_vec(hr), true).rmse == pooled[1].rmse);
  CHECK(aa::channel_metrics(as_vec(hm), as_vec(hr), true).fit_pct == pooled[1].fit_pct);
}

TEST_CASE("the disturbance predictor holds the model's error rate over the past (worked example)",
          "[analysis][evaluation][disturbance]") {
  // docs/evaluation.md: y(k) = k^2, y_model(k) = 10 k, 10 samples, h = 4, a past of 4 samples.
  // Window [4,8): e(j) = y - y_model = 0 -9 -16 -21 -24 for j = 0..4, slope -6; window [8,10):
  // e = -24 -25 -24 -21 -16 for j = 4..8, slope 2; the first window has no past: slope 0.
  Eigen::MatrixXd rate;
  const Eigen::MatrixXd rep = aa::anchor_with_disturbance(squares(10), ramp(10, 10.0), 4, 4, &rate);
  const double expected[] = {0, 10, 20, 30, 16, 20, 24, 28, 64, 76};
  const double slopes[] = {0, 0, 0, 0, -6, -6, -6, -6, 2, 2};
  for (Eigen::Index k = 0; k < 10; ++k) {
    INFO("k = " << k);
    CHECK_THAT(rep(k, 0), WithinAbs(expected[k], kExact));
    CHECK_THAT(rate(k, 0), WithinAbs(slopes[k], kExact));
  }
  // A model whose error grows at a constant rate is corrected exactly after the first window.
  const Eigen::MatrixXd measured = ramp(12, 3.0);
  const Eigen::MatrixXd exact = aa::anchor_with_disturbance(measured, ramp(12, 1.0), 4, 3);
  CHECK((exact - measured).bottomRows(8).cwiseAbs().maxCoeff() < kExact);
  // Through the protocol: the rate in units per second, in the CSV, and the baselines unchanged.
  aa::ProtocolOptions o;
  o.rate_hz = 2.0;
  o.horizon_s = 2.0;  // 4 samples; the past defaults to the horizon
  o.predictor = aa::Predictor::Disturbance;
  CHECK(o.past_samples() == 4);
  const aa::ProtocolOutput out = aa::apply_protocol({squares(10)}, {ramp(10, 10.0)}, o);
  REQUIRE(out.disturbance.size() == 1);
  CHECK_THAT(out.disturbance[0](5, 0), WithinAbs(-12.0, kExact));  // -6 per sample at 2 Hz
  CHECK_THAT(out.reported[0](9, 0), WithinAbs(76.0, kExact));
  std::ostringstream csv;
  aa::write_predictions_csv(csv, {"y"}, {0}, {0.0}, 2.0, {squares(10)}, out);
  CHECK(csv.str().rfind("segment,time_s,warmup,y,y_model,y_disturbance\n0,0,0,0,0,0\n", 0) == 0);
  o.past_s = 1.0;
  CHECK(o.past_samples() == 2);
  o.horizon_s = aa::kInfiniteHorizon;
  CHECK_FALSE(o.disturbance());  // free run: nothing to predict from the past
  CHECK(aa::parse_predictor("anchor") == aa::Predictor::Anchor);
  CHECK_THROWS_AS(aa::parse_predictor("kalman"), anemone::Error);
}

namespace {

// A linear plant as the input-disturbance predictor sees a model: y(k+1) = y(k) + u(k) per
// channel (an integrator, the worst case for an unmeasured input disturbance), state y(0) = 0 at
// the segment start; scales 1.
class IntegratorSimulator final : public aa::WindowSimulator {
 public:
  explicit IntegratorSimulator(Eigen::MatrixXd inputs) : inputs_(std::move(inputs)) {}
  Eigen::MatrixXd simulate(std::size_t, std::int64_t begin, std::int64_t end,
                           const Eigen::RowVectorXd& offset) override {
    ++calls;
    Eigen::RowVectorXd y = Eigen::RowVectorXd::Zero(inputs_.cols());
    for (std::int64_t k = 0; k < begin; ++k) y += inputs_.row(k);  // the free run's state
    Eigen::MatrixXd out(end - begin, inputs_.cols());
    for (std::int64_t k = begin; k < end; ++k) {
      out.row(k - begin) = y;
      y += inputs_.row(k) + offset;
    }
    return out;
  }
  std::int64_t earliest(std::size_t) const override { return 0; }
  Eigen::RowVectorXd input_scale() const override {
    return Eigen::RowVectorXd::Ones(inputs_.cols());
  }
  Eigen::RowVectorXd output_scale() const override {
    return Eigen::RowVectorXd::Ones(inputs_.cols());
  }
  int calls = 0;

 private:
  Eigen::MatrixXd inputs_;
};

}  // namespace

TEST_CASE("the input-disturbance predictor finds a constant input disturbance and predicts with it",
          "[analysis][evaluation][disturbance]") {
  // The plant runs with u + d, d = 0.5 unmeasured; the model sees u alone. With a past of 4
  // samples and a lead-in of 4, every window from the second on recovers d up to the ridge
  // (1e-3 per past sample against a gain of j for the j-th past sample) and predicts the
  // window almost exactly, where the anchored free run drifts by d per sample.
  const Eigen::Index n = 24;
  Eigen::MatrixXd u(n, 1);
  for (Eigen::Index k = 0; k < n; ++k) u(k, 0) = std::sin(0.7 * static_cast<double>(k));
  const double d = 0.5;
  Eigen::MatrixXd measured(n, 1), model(n, 1);
  double y = 0, ym = 0;
  for (Eigen::Index k = 0; k < n; ++k) {
    measured(k, 0) = y;
    model(k, 0) = ym;
    y += u(k, 0) + d;
    ym += u(k, 0);
  }
  IntegratorSimulator simulator(u);
  Eigen::MatrixXd offsets;
  const Eigen::MatrixXd rep =
      aa::anchor_with_input_disturbance(measured, model, 6, 4, simulator, 0, {false}, &offsets);
  const Eigen::MatrixXd anchored = aa::anchor(measured, model, 6);
  // The first window has no past: the anchored free run, c = 0.
  CHECK((rep.topRows(6) - anchored.topRows(6)).cwiseAbs().maxCoeff() == 0.0);
  CHECK(offsets.topRows(6).cwiseAbs().maxCoeff() == 0.0);
  for (Eigen::Index k = 6; k < n; ++k) {
    INFO("k = " << k);
    CHECK_THAT(offsets(k, 0), WithinAbs(d, 1e-3));
    CHECK_THAT(rep(k, 0), WithinAbs(measured(k, 0), 1e-2));
  }
  // The anchored free run misses d per sample: 2.5 at the end of a window of 6.
  CHECK_THAT(anchored(11, 0) - measured(11, 0), WithinAbs(-2.5, 1e-12));
  // Through the protocol: the estimate per input in physical units, in the CSV after the outputs.
  aa::ProtocolOptions o;
  o.rate_hz = 1.0;
  o.horizon_s = 6.0;
  o.past_s = 4.0;
  o.predictor = aa::Predictor::InputDisturbance;
  CHECK(o.input_disturbance());
  CHECK(o.from_past());
  CHECK_FALSE(o.disturbance());
  CHECK_THROWS_WITH(aa::apply_protocol({measured}, {model}, o),
                    Catch::Contains("re-simulates the model"));
  const aa::ProtocolOutput out =
      aa::apply_protocol({measured}, {model}, o, true, &simulator, {false});
  REQUIRE(out.input_disturbance.size() == 1);
  CHECK(out.disturbance.empty());
  CHECK((out.reported[0] - rep).cwiseAbs().maxCoeff() == 0.0);
  std::ostringstream csv;
  aa::write_predictions_csv(csv, {"y"}, {0}, {0.0}, 1.0, {measured}, out, {"u"});
  CHECK(csv.str().rfind("segment,time_s,warmup,y,y_model,u_disturbance\n0,0,0,0,0,0\n", 0) == 0);
  CHECK(aa::parse_predictor("input-disturbance") == aa::Predictor::InputDisturbance);
  CHECK(aa::to_string(aa::Predictor::InputDisturbance) == "input-disturbance");
  o.horizon_s = aa::kInfiniteHorizon;
  CHECK_FALSE(o.input_disturbance());
}
