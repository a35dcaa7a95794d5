// Folds and the no-leakage promise: what a fold trains on never depends on its held-out block.
#include <catch2/catch.hpp>

#include "anemone/analysis/workload.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/sweeps/folds.hpp"
#include "anemone/sweeps/trial.hpp"

namespace an = anemone::analysis;
namespace sw = anemone::sweeps;

namespace {

// A mission of `segments` segments at 10 Hz from the synthetic system, with a gap between them.
an::SequenceSet mission(const std::string& name, int segments, an::Index samples) {
  an::SequenceSet set;
  set.rate_hz = 10;
  set.input_channels = {{"u1", "N", false}, {"u2", "N", false}, {"u3", "N", false}};
  set.output_channels = {{"y1", "m", false}, {"y2", "deg", false}};
  double t = 0;
  for (int s = 0; s < segments; ++s) {
    const an::Sequence seq = an::synthetic_sequence(samples, 7 + s);
    set.inputs.push_back(seq.inputs);
    set.outputs.push_back(seq.outputs);
    set.start_s.push_back(t);
    set.mission.push_back(name);
    t += static_cast<double>(samples) / set.rate_hz + 3.0;  // a 3 s gap
  }
  return set;
}

sw::SweepSpec kfold_spec(int folds) {
  return sw::parse_sweep_spec(
      "name = \"k\"\n[data]\nmissions = [\"m\"]\ninputs = "
      "[\"u1\",\"u2\",\"u3\"]\noutputs = [\"y1\",\"y2\"]\nrate = 10\n"
      "[train]\nepochs = 3\nwindow = 100\ntrain-warmup = 10\nhidden = "
      "\"4\"\n[cv]\nfolds = " +
          std::to_string(folds) + "\n",
      "k.toml", ".");
}

}  // namespace

TEST_CASE(
    "blocked k-fold test blocks partition a mission's samples and each fold trains on "
    "the rest",
    "[sweeps][folds]") {
  const auto data = std::map<std::string, an::SequenceSet>{{"m", mission("m", 3, 701)}};
  const auto spec = kfold_spec(5);
  const auto folds = sw::make_folds(spec, data);
  REQUIRE(folds.size() == 5);
  an::Index tested = 0;
  for (const auto& f : folds) {
    const auto train = an::exclude_time(data.at("m"), f.train_exclude);
    const auto test = an::exclude_time(data.at("m"), f.test_exclude);
    CHECK(train.samples() + test.samples() == data.at("m").samples());
    // Blocks of equal sample count: floor(N i / k) boundaries.
    CHECK(test.samples() >= 2103 / 5);
    CHECK(test.samples() <= 2103 / 5 + 1);
    tested += test.samples();
    // No segment of either side crosses a gap or the held-out block.
    for (const auto* side : {&train, &test}) {
      for (std::size_t s = 0; s < side->segments(); ++s) CHECK(side->inputs[s].rows() <= 701);
    }
  }
  CHECK(tested == data.at("m").samples());
}

TEST_CASE("a fold's trained model does not depend on its held-out block (no leakage)",
          "[sweeps][folds][leakage]") {
  auto data = std::map<std::string, an::SequenceSet>{{"m", mission("m", 2, 600)}};
  const auto spec = kfold_spec(4);
  const auto folds = sw::make_folds(spec, data);
  const auto trials = sw::plan_trials(spec, folds, {{"m", "hash-of-m"}});
  const sw::TrialSpec& trial = trials.at(1);  // fold 1: its block lies inside segment 0
  REQUIRE(trial.fold.index == 1);
  const auto first = sw::run_trial(trial, spec, data, {{"m", "hash-of-m"}});
  REQUIRE(first.done);

  // Replace every sample of the held-out block by something else entirely.
  const auto test = an::exclude_time(data.at("m"), trial.fold.test_exclude);
  REQUIRE(test.samples() > 100);
  auto& set = data.at("m");
  an::Index changed = 0;
  for (std::size_t s = 0; s < set.segments(); ++s) {
    for (an::Index k = 0; k < set.inputs[s].rows(); ++k) {
      const double t = set.start_s[s] + static_cast<double>(k) / set.rate_hz;
      for (const auto& r : trial.fold.train_exclude) {
        if (t >= r.start_s && t < r.end_s) {
          set.inputs[s].row(k) *= -3.0;
          set.outputs[s].row(k).array() += 100.0;
          ++changed;
        }
      }
    }
  }
  REQUIRE(changed == test.samples());
  const auto second = sw::run_trial(trial, spec, data, {{"m", "hash-of-m"}});
  REQUIRE(second.done);
  const auto a = an::model_file_from_bytes(first.model, "first");
  const auto b = an::model_file_from_bytes(second.model, "second");
  // Parameters, normalization and the baselines fitted with them: bit-identical.
  CHECK(a.parameters.size() > 0);
  CHECK(a.parameters == b.parameters);
  CHECK(a.normalization.input_mean == b.normalization.input_mean);
  CHECK(a.normalization.output_std == b.normalization.output_std);
  CHECK(a.info["baselines"] == b.info["baselines"]);
  CHECK(first.result["epochs_run"] == second.result["epochs_run"]);
  CHECK(first.result["best_epoch"] == second.result["best_epoch"]);
  // The test metrics do see the change: the block is what the fold tests on.
  CHECK(first.result["metrics"] != second.result["metrics"]);
}

TEST_CASE("a mission with fewer samples than folds is refused", "[sweeps][folds]") {
  const auto data = std::map<std::string, an::SequenceSet>{{"m", mission("m", 1, 3)}};
  CHECK_THROWS_WITH(sw::make_folds(kfold_spec(5), data), Catch::Contains("fewer than the 5 folds"));
}

TEST_CASE("the same trial with another seed, fold or configuration has another key",
          "[sweeps][trial]") {
  const auto data = std::map<std::string, an::SequenceSet>{{"m", mission("m", 1, 500)}};
  const auto spec = kfold_spec(3);
  const auto folds = sw::make_folds(spec, data);
  const auto trials = sw::plan_trials(spec, folds, {{"m", "h"}});
  REQUIRE(trials.size() == 3);
  CHECK(trials[0].key != trials[1].key);
  // A different dataset hash is a different key; the same inputs give the same keys.
  CHECK(sw::plan_trials(spec, folds, {{"m", "h2"}})[0].key != trials[0].key);
  CHECK(sw::plan_trials(spec, folds, {{"m", "h"}})[0].key == trials[0].key);
  // A spelled-out default is the same configuration: "0.005" is lr's default.
  auto spec2 = spec;
  spec2.fixed["lr"] = "0.0050";
  CHECK(sw::plan_trials(spec2, folds, {{"m", "h"}})[0].key == trials[0].key);
}

TEST_CASE("a fold's baselines fitted by one process serve another's trials of that fold unrefitted",
          "[sweeps][baselines]") {
  const an::SequenceSet data = mission("m", 2, 300);
  sw::Fold fold;
  fold.train_missions = {"m"};
  sw::Fold other = fold;
  other.train_exclude = {an::parse_time_range("m=0:5")};
  REQUIRE(sw::BaselineCache::key(fold) != sw::BaselineCache::key(other));

  sw::BaselineCache here;  // the rank that fits first
  CHECK_FALSE(here.find(sw::BaselineCache::key(fold)).has_value());
  const std::string fitted = here.get(fold, data);
  CHECK(fitted == an::baselines_to_json(an::fit_baselines(data.inputs, data.outputs)));
  REQUIRE(here.find(sw::BaselineCache::key(fold)) == fitted);
  CHECK_FALSE(here.find(sw::BaselineCache::key(other)).has_value());

  sw::BaselineCache there;  // another rank, sent the fit
  there.put(sw::BaselineCache::key(fold), fitted);
  // Its trials take the fit it was given, whatever data they pass (none is fitted again).
  CHECK(there.get(fold, mission("m", 1, 200)) == fitted);
  // What a rank has fitted or holds is kept: a second fit sent later changes nothing.
  there.put(sw::BaselineCache::key(fold), "{}");
  CHECK(there.get(fold, data) == fitted);
}
