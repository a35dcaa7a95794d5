// Retraining: a warm-started model starts from its parent's parameters (it computes exactly the
// parent's function before its first step) and training on the new mission does not end worse
// than the parent on the figure the trainer keeps its epoch on (the validation tail of the new
// training data): the start is epoch 0; a retrain spec keeps the parent's settings and names its
// configurations.
#include <catch2/catch.hpp>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/analysis/train.hpp"
#include "anemone/analysis/workload.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/sweeps/retrain.hpp"
#include "anemone/sweeps/trial.hpp"

namespace an = anemone::analysis;
namespace sw = anemone::sweeps;

namespace {

an::SequenceSet mission(const std::string& name, std::uint64_t seed) {
  an::SequenceSet set;
  set.rate_hz = 10;
  set.input_channels = {{"u1", "N", false}, {"u2", "N", false}, {"u3", "N", false}};
  set.output_channels = {{"y1", "m", false}, {"y2", "deg", false}};
  const an::Sequence seq = an::synthetic_sequence(1500, seed);
  set.inputs.push_back(seq.inputs);
  set.outputs.push_back(seq.outputs);
  set.start_s.push_back(0.0);
  set.mission.push_back(name);
  return set;
}

an::TrainJob job(const std::string& lr = "0.005", const std::string& epochs = "40") {
  return an::make_train_job({{"inputs", "u1,u2,u3"},
                             {"outputs", "y1,y2"},
                             {"rate", "10"},
                             {"hidden", "4"},
                             {"epochs", epochs},
                             {"window", "100"},
                             {"train-warmup", "10"},
                             {"patience", "0"},
                             {"lr", lr}});
}

// The trainer's loss of `model` on `data` (normalized by the model's own normalization).
double loss(const an::ModelFile& model, const an::SequenceSet& data) {
  return an::sequence_loss(model.network(), an::normalized_sequences(data, model.normalization),
                           model.options.loss(), 1);
}

// The figure the trainer keeps its epoch on: the trainer's loss of `model` on the validation tail
// of `data` as train_batch() splits it, in the model's normalization.
double validation_loss(const an::ModelFile& model, const an::SequenceSet& data) {
  const an::DataSplit split =
      an::split_data(an::normalized_sequences(data, model.normalization), model.options);
  REQUIRE(!split.validation.empty());
  return an::sequence_loss(model.network(), split.validation, model.options.loss(), 1,
                           model.options.initial_state);
}

}  // namespace

TEST_CASE(
    "a warm-started model starts from its parent's parameters and ends at least as good on the "
    "new mission's training data",
    "[sweeps][retrain]") {
  const an::SequenceSet old_data = mission("old", 7);
  const an::SequenceSet new_data = mission("new", 11);
  an::ModelFile parent = an::new_model(job(), old_data, {"old"}, {"h-old"});
  an::fit_model(parent, old_data);

  an::ModelFile child = an::new_model(job(), new_data, {"new"}, {"h-new"});
  an::warm_start(child, parent);
  CHECK(child.parameters == parent.parameters);
  // Before its first step it is the parent, bit for bit, on the new data.
  const auto before_child = an::simulate_model(child, new_data);
  const auto before_parent = an::simulate_model(parent, new_data);
  REQUIRE(before_child.size() == before_parent.size());
  for (std::size_t s = 0; s < before_child.size(); ++s) CHECK(before_child[s] == before_parent[s]);

  const double start = loss(parent, new_data);
  const double start_val = validation_loss(parent, new_data);
  const an::TrainSummary summary = an::fit_model(child, new_data);
  CHECK(summary.epochs_run == 40);
  const double end = loss(child, new_data);
  const double end_val = validation_loss(child, new_data);
  INFO("parent " << start << " (validation tail " << start_val << "), retrained " << end << " ("
                 << end_val << "), best epoch " << summary.best_epoch);
  // The promise: on the validation tail the kept model is the best of the start and every epoch,
  // and this figure is the one the summary reports.
  CHECK(end_val == summary.best_loss);
  CHECK(end_val <= start_val);
  // On this data the epochs improve on the start, and the whole new mission's loss falls too
  // (an outcome here, not a promise: the training windows do not select the epoch).
  CHECK(summary.best_epoch > 0);
  CHECK(end_val < start_val);
  CHECK(end <= start);
  // A fresh model of the same data and seed ends elsewhere: the start mattered.
  an::ModelFile fresh = an::new_model(job(), new_data, {"new"}, {"h-new"});
  an::fit_model(fresh, new_data);
  CHECK(fresh.parameters != child.parameters);
  // Provenance stays the new training's.
  CHECK(child.info["missions"] == nlohmann::json::array({"new"}));
}

TEST_CASE("a retraining whose every epoch is worse than the start keeps the parent's model",
          "[sweeps][retrain]") {
  const an::SequenceSet old_data = mission("old", 7);
  const an::SequenceSet new_data = mission("new", 11);
  an::ModelFile parent = an::new_model(job(), old_data, {"old"}, {"h-old"});
  an::fit_model(parent, old_data);
  // A step size far too large: every Adam step throws the parameters away from the start. Three
  // epochs: over 40 such steps a run can wander back below the start (the clang ASan build's
  // 30th epoch did), over three it cannot come close (its losses: 32, 1.4, 1.2 against 0.09).
  an::ModelFile child = an::new_model(job("1", "3"), new_data, {"new"}, {"h-new"});
  an::warm_start(child, parent);
  const double start_val = validation_loss(parent, new_data);
  const an::TrainSummary summary = an::fit_model(child, new_data);
  INFO(summary.message << "; curve " << nlohmann::json(summary.curve.val).dump());
  CHECK(summary.best_epoch == 0);
  CHECK(child.parameters == parent.parameters);
  CHECK(validation_loss(child, new_data) == start_val);
  CHECK(summary.best_loss == start_val);
}

TEST_CASE("warm start refuses a model of another architecture, naming both", "[sweeps][retrain]") {
  const an::SequenceSet data = mission("m", 7);
  an::ModelFile a = an::new_model(job(), data, {"m"}, {"h"});
  an::TrainJob other = job();
  other.architecture.hidden = {8};
  an::ModelFile b = an::new_model(other, data, {"m"}, {"h"});
  try {
    an::warm_start(b, a);
    FAIL("no error");
  } catch (const anemone::Error& e) {
    const std::string m = e.what();
    CHECK(m.find(an::layers_text(a.spec)) != std::string::npos);
    CHECK(m.find(an::layers_text(b.spec)) != std::string::npos);
  }
}

TEST_CASE(
    "a retrain trial of a deep-recipe parent trains, and its train_command gives the same "
    "model",
    "[sweeps][retrain]") {
  // The parent: --recipe deep, as a sweep trial of a configuration that names it.
  const an::TrainOptionValues data_options = {
      {"inputs", "u1,u2,u3"}, {"outputs", "y1,y2"},   {"rate", "10"},   {"epochs", "4"},
      {"window", "100"},      {"train-warmup", "10"}, {"patience", "0"}};
  const std::map<std::string, an::SequenceSet> data = {{"old", mission("old", 7)},
                                                       {"new", mission("new", 11)}};
  const std::map<std::string, std::string> hashes = {{"old", "h-old"}, {"new", "h-new"}};
  auto load = [&](const std::string& m) {
    return [&data, &hashes, m](const an::DatasetSettings&, std::vector<std::string>& h) {
      h = {hashes.at(m)};
      return data.at(m);
    };
  };
  an::TrainRequest parent_request;
  parent_request.given = data_options;
  parent_request.given["recipe"] = "deep";
  parent_request.missions = {"old"};
  parent_request.load = load("old");
  const an::ModelFile parent = an::train(parent_request).model;
  const an::ModelFile linear_default = [&] {
    an::TrainRequest r;
    r.given = data_options;
    r.given["recipe"] = "linear";
    r.load = load("old");
    return an::train(r).model;
  }();
  REQUIRE(an::layers_text(parent.spec) != an::layers_text(linear_default.spec));

  // The retrain trial names no architecture: it trains the parent's (its recipe's) network, as
  // `train --warm-start PARENT` with the trial's options does.
  const sw::SweepSpec spec = sw::parse_sweep_spec(
      "name = \"r\"\n[data]\nmissions = [\"new\"]\ninputs = [\"u1\",\"u2\",\"u3\"]\n"
      "outputs = [\"y1\",\"y2\"]\nrate = 10\n[eval]\nhorizons = [\"inf\"]\n",
      "r.toml", ".");
  sw::TrialSpec trial;
  trial.key = "retrain-trial-key";
  trial.given = data_options;
  trial.given["seed"] = "1";
  trial.fold.train_missions = {"new"};
  trial.fold.test_missions = {"new"};
  trial.init_trial = "parent-trial-key";
  const sw::TrialOutcome out =
      sw::run_trial(trial, spec, data, hashes, {}, nullptr, nullptr, &parent);
  INFO(out.reason);
  REQUIRE(out.done);
  const an::ModelFile retrained = an::model_file_from_bytes(out.model, "retrained");
  CHECK(an::layers_text(retrained.spec) == an::layers_text(parent.spec));
  CHECK(retrained.parameters != parent.parameters);  // it trained

  an::TrainRequest command;  // train --mission new --warm-start PARENT, the trial's options
  command.given = trial.given;
  command.missions = {"new"};
  command.load = load("new");
  command.warm_start = &parent;
  const an::ModelFile by_command = an::train(command).model;
  CHECK(by_command.parameters == retrained.parameters);
  CHECK(by_command.info["given_options"] == retrained.info["given_options"]);
  CHECK(retrained.info["given_options"]["recipe"] == "deep");
}

namespace {

// A finished parent sweep over hidden = 2, 4, 8 ranked by `metric`, one done trial per
// configuration (and seed) whose rank value is `values[i]`.
// NOLINTNEXTLINE(bugprone-exception-escape): false positive for any struct with a json member
struct Parent {
  sw::SweepRecord record;
  std::vector<sw::TrialRecord> trials;
};

Parent parent_sweep(const std::string& metric, const std::vector<double>& values,
                    const std::vector<std::uint64_t>& seeds = {1}) {
  Parent p;
  std::string seed_list;
  for (auto s : seeds) seed_list += (seed_list.empty() ? "" : ", ") + std::to_string(s);
  p.record.id = "parent";
  p.record.spec_path = "parent.toml";
  p.record.spec_text =
      "name = \"p\"\n[data]\nmissions = [\"a\", \"b\"]\nrate = 10\n"
      "[grid]\nhidden = [\"2\", \"4\", \"8\"]\n[cv]\nseeds = [" +
      seed_list + "]\n[report]\nrank_by = { metric = \"" + metric + "\" }\n";
  const sw::SweepSpec spec = sw::stored_spec(p.record);
  const auto configs = spec.configurations();
  for (std::size_t c = 0; c < configs.size(); ++c) {
    for (std::size_t s = 0; s < seeds.size(); ++s) {
      auto given = configs[c];
      given["seed"] = std::to_string(seeds[s]);
      sw::TrialRecord t;
      t.key = "k" + std::to_string(c) + "-" + std::to_string(seeds[s]);
      t.state = sw::TrialState::Done;
      t.configuration = nlohmann::json(an::resolve_train_options(given));
      t.seed = seeds[s];
      const double v = values[c] + static_cast<double>(s);
      t.result = {{"metrics", {{"inf", {{"y", {{metric, v}}}}}}}};
      p.trials.push_back(t);
    }
  }
  return p;
}

}  // namespace

TEST_CASE("retrain chooses the configurations sweep results ranks first, by the metric's direction",
          "[sweeps][retrain][rank]") {
  // fit_pct is higher-better: hidden=4 (70), then hidden=8 (60).
  Parent p = parent_sweep("fit_pct", {50.0, 70.0, 60.0});
  CHECK(sw::retrain_spec(p.record, p.trials, {"c", "d"}, 2).retrain_configurations ==
        std::vector<int>{2, 3});
  // nrmse is lower-better: hidden=2 (0.5), then hidden=8 (0.6).
  p = parent_sweep("nrmse", {0.5, 0.7, 0.6});
  CHECK(sw::retrain_spec(p.record, p.trials, {"c", "d"}, 2).retrain_configurations ==
        std::vector<int>{1, 3});
  // A tie keeps the grid's order, as the ranking lists it.
  p = parent_sweep("nrmse", {0.7, 0.5, 0.5});
  CHECK(sw::retrain_spec(p.record, p.trials, {"c", "d"}, 3).retrain_configurations ==
        std::vector<int>{2, 3, 1});
}

TEST_CASE("a retrain trial starts from the parent's best trial of its configuration and seed",
          "[sweeps][retrain][rank]") {
  // Two seeds: seed 2's trial scores 1 more than seed 1's. Under fit_pct (higher-better) a seed
  // missing from the retrain falls back to the best trial of its configuration: seed 2's.
  const Parent p = parent_sweep("fit_pct", {50.0, 70.0, 60.0}, {1, 2});
  const sw::SweepSpec parent_spec = sw::stored_spec(p.record);
  sw::SweepSpec spec = sw::retrain_spec(p.record, p.trials, {"c", "d"}, 1);
  spec.seeds = {1, 3};
  const sw::InitTrials init = sw::warm_start_trials(spec, parent_spec, p.trials);
  CHECK(init.at({0, 1}) == "k1-1");  // the same seed
  CHECK(init.at({0, 3}) == "k1-2");  // no seed 3: the better of seeds 1 and 2
  const Parent q = parent_sweep("nrmse", {0.5, 0.7, 0.6}, {1, 2});
  spec = sw::retrain_spec(q.record, q.trials, {"c", "d"}, 1);
  spec.seeds = {3};
  CHECK(sw::warm_start_trials(spec, sw::stored_spec(q.record), q.trials).at({0, 3}) == "k0-1");
}
