// One training (train.hpp).

#include "anemone/analysis/train.hpp"

#include <cstdint>
#include <utility>

#include "anemone/schema/error.hpp"

namespace anemone::analysis {

TrainResult train(const TrainRequest& request) {
  if (!request.load) throw Error("train: no data loader");
  auto phase = [&](const char* name) {
    if (request.on_phase) request.on_phase(name);
  };
  TrainResult result;
  // A warm start without architecture options trains the model's own (its recipe's) network.
  result.options =
      request.warm_start ? warm_start_options(request.given, *request.warm_start) : request.given;
  TrainJob job = make_train_job(result.options);
  job.exclude = request.exclude;
  job.options.threads = request.threads;

  std::vector<std::string> hashes;
  const DatasetSettings& settings = request.resume ? request.resume->dataset : job.dataset;
  const SequenceSet data = exclude_time(request.load(settings, hashes), job.exclude);
  phase("data");

  if (request.choice) {
    result.choice = *request.choice;
  } else if (!request.resume && !request.warm_start) {
    result.choice = choose_recipe(result.options, data, request.callbacks, request.threads);
    if (result.choice.interrupted) {
      result.interrupted_choosing = true;
      return result;
    }
    if (result.choice.selected() && request.on_choice) request.on_choice(result.choice);
    phase("choice");
  }
  if (!request.resume) {
    // An ensemble's members share the first member's choice, each with its own seed.
    const std::uint64_t seed = job.options.seed;
    apply_recipe(job, result.choice);
    if (request.choice) job.options.seed = seed;
  }

  const std::string baselines =
      request.baselines && !request.resume ? request.baselines(data) : std::string();
  phase("baselines");
  result.model = request.resume ? resume_model(*request.resume, hashes, job.exclude, result.options,
                                               job.options.epochs, request.threads)
                                : new_model(job, data, request.missions, hashes,
                                            baselines.empty() ? nullptr : &baselines);
  if (!request.resume) record_given_options(result.model, result.options);
  if (request.warm_start && !request.resume) warm_start(result.model, *request.warm_start);
  if (result.choice.selected()) result.model.info["recipe"] = recipe_choice_json(result.choice);
  phase("model");
  if (request.on_start) request.on_start(result.model, data, result.options);
  result.summary = fit_model(result.model, data, request.callbacks);
  phase("fit");
  return result;
}

ModelFile checkpoint_of(const ModelFile& model, const TrainerState& state) {
  ModelFile ck = model;
  ck.parameters = state.parameters;
  ck.state = state;
  return ck;
}

}  // namespace anemone::analysis
