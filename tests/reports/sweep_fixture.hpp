#pragma once
// A synthetic sweep whose ranking, flags and tests are known (tests/reports/sweep_report_test.cpp
// explains the numbers), shared by the sweep report tests and the external-tool tests.
#include <cmath>
#include <string>
#include <vector>

#include "anemone/reports/sweep_report.hpp"

namespace anemone::test::sweep_fixture {

using namespace anemone::reports;

constexpr int kFolds = 5;
constexpr int kSeeds = 2;
constexpr double kHoldFit5 = 59.5;  // hold's fit at 5 s, both outputs
constexpr double kArxFitInf = 55.0;

struct Architecture {
  int p, q, hidden, index;
  double base() const { return 40.0 + 10.0 * p + 5.0 * q + (hidden == 8 ? 8.0 : 0.0); }
  std::string label() const {
    return "P=" + std::to_string(p) + " Q=" + std::to_string(q) +
           " hidden=" + std::to_string(hidden);
  }
  std::int64_t parameters() const { return hidden * (3 * (q + 1) + p + 2) + 2 * (q + p + 1); }
};

inline std::vector<Architecture> architectures() {
  std::vector<Architecture> all;
  for (int p : {1, 2})
    for (int q : {0, 1})
      for (int hidden : {4, 8}) all.push_back({p, q, hidden, static_cast<int>(all.size())});
  return all;
}

// Per (architecture, fold, seed) noise in {-1, -0.5, 0, 0.5, 1}; over the ten (fold, seed) pairs
// of one architecture each value occurs twice, so the mean fit is exactly base().
inline double noise(const Architecture& a, int fold, int seed) {
  return ((fold * 7 + seed * 3 + a.index) % 5 - 2) * 0.5;
}

inline OutputScore score(double fit, double scale) {
  return {(100.0 - fit) / 100.0 * scale, (100.0 - fit) / 100.0, fit,
          3.0 * (100.0 - fit) / 100.0 * scale};
}

// fit at horizon 5 for depth; inf is 20 lower, heading 5 lower.
inline HorizonScores scores(double fit5) {
  HorizonScores m;
  m["5"]["depth"] = score(fit5, 0.5);
  m["5"]["heading"] = score(fit5 - 5.0, 20.0);
  m["inf"]["depth"] = score(fit5 - 20.0, 0.5);
  m["inf"]["heading"] = score(fit5 - 25.0, 20.0);
  return m;
}

inline HorizonScores constant_scores(double fit5, double fit_inf) {
  HorizonScores m;
  for (const char* output : {"depth", "heading"}) {
    const double scale = std::string(output) == "depth" ? 0.5 : 20.0;
    m["5"][output] = score(fit5, scale);
    m["inf"][output] = score(fit_inf, scale);
  }
  return m;
}

inline SweepReportInput synthetic_sweep() {
  SweepReportInput input;
  input.title = "Sweep 7: small.toml on pool_1";
  input.outputs = {{"depth", "m"}, {"heading", "deg"}};
  input.horizons = {"5", "inf"};
  for (const auto& a : architectures()) {
    for (int fold = 0; fold < kFolds; ++fold) {
      for (int seed = 1; seed <= kSeeds; ++seed) {
        TrialResult t;
        t.configuration = a.label();
        t.options = {{"p", std::to_string(a.p)},
                     {"q", std::to_string(a.q)},
                     {"hidden", std::to_string(a.hidden)}};
        t.fold = fold;
        t.seed = seed;
        t.parameters = a.parameters();
        t.training_s = 0.01 * a.parameters() + fold;
        t.metrics = scores(a.base() + noise(a, fold, seed));
        for (int epoch = 0; epoch < 20; ++epoch) {
          t.curve.epoch.push_back(epoch);
          t.curve.training_loss.push_back((1.0 + 10.0 / (epoch + 1)) * (100.0 - a.base()) / 100.0);
          t.curve.validation_loss.push_back(1.1 * t.curve.training_loss.back());
        }
        input.trials.push_back(t);
      }
    }
  }
  for (int fold = 0; fold < kFolds; ++fold) {
    input.baselines.push_back({"hold", fold, constant_scores(kHoldFit5, 0.0)});
    input.baselines.push_back({"training_mean", fold, constant_scores(-10.0, -10.0)});
    input.baselines.push_back({"arx", fold, constant_scores(50.0, kArxFitInf)});
  }
  input.provenance.database = "campaign.db";
  input.provenance.sweep_id = "7";
  input.provenance.dataset_hashes = {{"pool_1", "9f86d081"}};
  input.provenance.program_version = "anemone 0.1.0";
  input.provenance.date = "2026-12-17T21:00:00Z";
  return input;
}

// The synthetic sweep with what a real one adds from its stored models: the seed ensembles (fit
// 1 above the architecture's base, fold offsets -1..1 that average to 0) and, as a per-mission
// sweep would, a transfer table over two missions (one name to escape).
inline SweepReportInput synthetic_sweep_with_ensembles() {
  SweepReportInput input = synthetic_sweep();
  for (const auto& a : architectures()) {
    for (int fold = 0; fold < kFolds; ++fold)
      input.ensembles.push_back(
          {a.label(), fold, kSeeds, scores(a.base() + 1.0 + 0.5 * (fold - 2))});
  }
  input.transfer_missions = {"pool_1", "lake<script>_2"};
  input.transfer.push_back(
      {"pool_1", "P=2 Q=1 hidden=8", {{"pool_1", 70.5}, {"lake<script>_2", 40.25}}});
  input.transfer.push_back(
      {"lake<script>_2", "P=1 Q=1 hidden=4", {{"pool_1", 35.0}, {"lake<script>_2", 60.125}}});
  return input;
}

}  // namespace anemone::test::sweep_fixture
