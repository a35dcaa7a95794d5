#include "anemone/sweeps/trial.hpp"

#include <time.h>

#include <chrono>
#include <cmath>

#include "anemone/analysis/train.hpp"
#include "anemone/analysis/workload.hpp"
#include "anemone/logger/hash.hpp"
#include "anemone/schema/error.hpp"

namespace anemone::sweeps {
namespace {

namespace an = anemone::analysis;

// This thread's CPU time (seconds): beside the wall times of a trial's phases it tells a slower
// computation from a trainer that was not on a core (a busy machine, a rank bound to a busy core).
double thread_cpu_s() {
  timespec t{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Wall seconds of a trial's consecutive phases, by name (result["phases"]).
class PhaseClock {
 public:
  PhaseClock() : cpu_start_(thread_cpu_s()) {}
  void lap(const char* phase) {
    const auto now = std::chrono::steady_clock::now();
    phases_[phase] = std::chrono::duration<double>(now - last_).count();
    last_ = now;
  }
  nlohmann::json json() const {
    nlohmann::json j = phases_;
    j["cpu_s"] = thread_cpu_s() - cpu_start_;
    return j;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
  double cpu_start_;
  std::map<std::string, double> phases_;
};

std::string shell_quote(const std::string& text) {
  bool plain = !text.empty();
  for (char c : text) {
    plain = plain && (std::isalnum(static_cast<unsigned char>(c)) ||
                      std::string_view("_.,:=+-/@%").find(c) != std::string_view::npos);
  }
  if (plain) return text;
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

// " --name value", or " --name=value" when the value starts with '-' (so that it cannot be
// read as an option).
std::string option_text(const std::string& name, const std::string& value) {
  if (!value.empty() && value.front() == '-') return " --" + name + "=" + shell_quote(value);
  return " --" + name + " " + shell_quote(value);
}

}  // namespace

std::string train_command(const an::TrainOptionValues& given, const Fold& fold) {
  std::string cmd = "anemone train";
  for (const auto& m : fold.train_missions) cmd += option_text("mission", m);
  for (const auto& r : fold.train_exclude) cmd += option_text("exclude", an::to_string(r));
  for (const auto& info : an::train_option_table()) {
    auto it = given.find(info.name);
    if (it == given.end()) continue;
    if (info.flag) {
      if (it->second == "true") cmd += " --" + info.name;
    } else if (info.repeatable) {
      for (const auto& item : an::split_option_list(it->second)) {
        cmd += option_text(info.name, an::join_option_list({item}));
      }
    } else {
      cmd += option_text(info.name, it->second);
    }
  }
  return cmd;
}

std::vector<TrialSpec> plan_trials(const SweepSpec& spec, const std::vector<Fold>& folds,
                                   const std::map<std::string, std::string>& dataset_hashes,
                                   const InitTrials& init) {
  std::vector<TrialSpec> trials;
  const auto configurations = spec.configurations();
  for (std::size_t c = 0; c < configurations.size(); ++c) {
    for (const auto& fold : folds) {
      for (std::uint64_t seed : spec.seeds) {
        TrialSpec t;
        t.configuration = static_cast<int>(c);
        t.given = configurations[c];
        t.given["seed"] = std::to_string(seed);
        t.resolved = an::resolve_train_options(t.given);
        t.fold = fold;
        t.seed = seed;
        t.train_command = train_command(t.given, fold);
        if (!spec.retrain_parent.empty()) {
          auto it = init.find({t.configuration, seed});
          if (it == init.end()) {
            throw Error("retrain sweep: no model of sweep " + spec.retrain_parent +
                        " to start configuration " + std::to_string(c + 1) + ", seed " +
                        std::to_string(seed) + " from");
          }
          t.init_trial = it->second;
          // The same command line, after exporting the parent's model it starts from.
          const std::string model = it->second.substr(0, 12) + ".model";
          std::string command = "anemone sweep export-model --trial " + it->second;
          command.append(" --out ").append(model).append(" && ").append(t.train_command);
          t.train_command = command.append(" --warm-start ").append(model);
        }
        const an::TrainJob job = an::make_train_job(t.given);
        t.cost = an::flops_per_step(an::network_spec(job)) * job.options.epochs;
        nlohmann::json datasets = nlohmann::json::object();
        for (const auto* list : {&fold.train_missions, &fold.test_missions}) {
          for (const auto& m : *list) datasets[m] = dataset_hashes.at(m);
        }
        nlohmann::json fold_json = fold.to_json();
        fold_json.erase("index");  // the same fold in another sweep is the same data
        fold_json.erase("label");
        nlohmann::json identity = {
            {"numerics", kNumericsVersion},
            {"datasets", datasets},
            {"configuration", t.resolved},
            {"fold", fold_json},
            {"seed", seed},
            {"eval",
             {{"horizons", spec.horizons},
              {"warmup_s", spec.warmup_s ? nlohmann::json(*spec.warmup_s) : nlohmann::json()}}}};
        if (!t.init_trial.empty()) identity["init"] = t.init_trial;  // other keys unchanged
        if (spec.predictor != an::Predictor::Anchor) {               // likewise
          identity["eval"]["predictor"] = an::to_string(spec.predictor);
          identity["eval"]["past_s"] = spec.past_s;
        }
        t.key = logger::sha256_hex(identity.dump());
        trials.push_back(std::move(t));
      }
    }
  }
  return trials;
}

std::string BaselineCache::key(const Fold& fold) {
  return nlohmann::json{{"missions", fold.train_missions},
                        {"exclude", fold.to_json()["train_exclude"]}}
      .dump();
}

std::shared_ptr<BaselineCache::Entry> BaselineCache::entry(const std::string& key) {
  std::lock_guard lock(mutex_);
  auto& slot = by_fold_[key];
  if (!slot) slot = std::make_shared<Entry>();
  return slot;
}

std::string BaselineCache::get(const Fold& fold, const an::SequenceSet& train_data) {
  const auto e = entry(key(fold));
  // One fit per fold: a second worker on the same fold waits for the first one's result.
  std::call_once(e->once, [&] {
    e->json = an::baselines_to_json(an::fit_baselines(train_data.inputs, train_data.outputs));
    e->ready = true;
  });
  return e->json;
}

std::optional<std::string> BaselineCache::find(const std::string& key) {
  std::shared_ptr<Entry> e;
  {
    std::lock_guard lock(mutex_);
    auto it = by_fold_.find(key);
    if (it == by_fold_.end()) return std::nullopt;
    e = it->second;
  }
  if (!e->ready) return std::nullopt;
  return e->json;
}

void BaselineCache::put(const std::string& key, const std::string& json) {
  const auto e = entry(key);
  std::call_once(e->once, [&] {
    e->json = json;
    e->ready = true;
  });
}

an::SequenceSet gather(const std::map<std::string, an::SequenceSet>& data,
                       const std::vector<std::string>& missions) {
  an::SequenceSet all;
  for (const auto& m : missions) all.append(data.at(m));
  return all;
}

TrialOutcome run_trial(const TrialSpec& trial, const SweepSpec& spec,
                       const std::map<std::string, an::SequenceSet>& data,
                       const std::map<std::string, std::string>& dataset_hashes,
                       const TrialCallbacks& callbacks, const an::ModelFile* resume,
                       BaselineCache* baselines, const an::ModelFile* init) {
  TrialOutcome out;
  try {
    const auto start = std::chrono::steady_clock::now();
    PhaseClock phases;
    // train: exactly what `anemone train` does with trial.train_command.
    if (!trial.init_trial.empty() && !resume && !init)
      throw Error("trial " + trial.key.substr(0, 12) + ": the model to start from is missing");
    an::TrainRequest request;
    request.given = trial.given;
    request.exclude = trial.fold.train_exclude;
    request.missions = trial.fold.train_missions;
    request.load = [&](const an::DatasetSettings&, std::vector<std::string>& hashes) {
      for (const auto& m : trial.fold.train_missions) hashes.push_back(dataset_hashes.at(m));
      return gather(data, trial.fold.train_missions);
    };
    request.resume = resume;
    if (!trial.init_trial.empty()) request.warm_start = init;  // as `train --warm-start` does
    if (baselines) {
      request.baselines = [&](const an::SequenceSet& train_data) {
        return baselines->get(trial.fold, train_data);
      };
    }
    const an::ModelFile* training = nullptr;  // the model in its fit (on_start)
    request.on_start = [&](const an::ModelFile& model, const an::SequenceSet&,
                           const an::TrainOptionValues&) { training = &model; };
    if (callbacks.on_epoch) {
      request.callbacks.on_epoch = [&](const an::EpochReport& r, const an::TrainerState& state) {
        // During the choice there is no model to checkpoint yet.
        return callbacks.on_epoch(
            r, [&] { return training ? an::checkpoint_of(*training, state) : an::ModelFile{}; });
      };
    }
    request.on_phase = [&](const char* name) {
      static const std::map<std::string, const char*> kKeys = {{"data", "data_s"},
                                                               {"choice", "recipe_s"},
                                                               {"baselines", "baselines_s"},
                                                               {"model", "model_s"},
                                                               {"fit", "fit_s"}};
      phases.lap(kKeys.at(name));
    };
    an::TrainResult trained = an::train(request);
    if (trained.interrupted_choosing) {
      out.interrupted = true;
      return out;
    }
    const an::ModelFile& model = trained.model;
    const an::TrainSummary& summary = trained.summary;
    if (summary.status == an::TrainStatus::Interrupted) {
      out.interrupted = true;
      return out;
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    out.curve = model.info["summary"]["learning_curve"];
    out.result = {{"parameters", model.network().parameter_count()},
                  {"epochs_run", summary.epochs_run},
                  {"best_epoch", summary.best_epoch},
                  {"seconds", seconds},
                  {"train_seconds", summary.seconds},
                  {"status", an::to_string(summary.status)},
                  {"kernels", std::string(an::kernel_build())}};
    if (summary.status == an::TrainStatus::NonFinite) {
      out.reason = "non-finite loss: " + summary.message;
      return out;
    }
    if (summary.status == an::TrainStatus::NoData) {
      out.reason = "no training data: " + summary.message;
      return out;
    }
    // eval: exactly what `anemone eval --model MODEL --mission ... --exclude ... --horizon H
    // [--warmup W] --json` does, horizon by horizon.
    const an::SequenceSet test_data =
        an::exclude_time(gather(data, trial.fold.test_missions), trial.fold.test_exclude);
    if (test_data.segments() == 0) throw Error("the fold has no test data");
    const auto output =
        an::model_output({model}, test_data, an::EvalMode::Simulation, {}, spec.warmup_s);
    nlohmann::json metrics = nlohmann::json::object();
    nlohmann::json baseline_metrics = nlohmann::json::object();
    auto pick = [](const nlohmann::json& m) {
      return nlohmann::json{{"rmse", m["rmse"]},
                            {"fit_pct", m["fit_pct"]},
                            {"nrmse", m["nrmse"]},
                            {"max_abs", m["max_abs"]}};
    };
    for (const auto& h : spec.horizons) {
      const auto report =
          an::evaluate_output(model, test_data, output, an::parse_horizon(h), spec.warmup_s,
                              /*residual_tests=*/false, spec.predictor, spec.past_s);
      const auto j = nlohmann::json::parse(an::report_to_json(report));
      for (const auto& [channel, m] : j["outputs"].items()) {
        if (!m["rmse"].is_number()) {
          // NOLINTBEGIN(performance-inefficient-string-concatenation): built once, then returned
          out.reason =
              "diverged: the model's output on " + channel + " at horizon " + h + " is not finite";
          // NOLINTEND(performance-inefficient-string-concatenation)
          return out;
        }
        metrics[h][channel] = pick(m);
      }
      for (const auto& [name, per_channel] : j["baselines"].items()) {
        for (const auto& [channel, m] : per_channel.items())
          baseline_metrics[name][h][channel] = pick(m);
      }
    }
    out.result["metrics"] = metrics;
    out.result["baselines"] = baseline_metrics;
    phases.lap("eval_s");
    out.model = an::model_file_bytes(model);
    phases.lap("model_file_s");
    out.result["phases"] = phases.json();
    out.done = true;
  } catch (const std::exception& e) {
    out.done = false;
    out.reason = describe(e);
  }
  return out;
}

std::optional<an::ModelFile> decode_checkpoint(const std::string& bytes, const std::string& key,
                                               std::string* warning) {
  if (bytes.empty()) return std::nullopt;
  try {
    return an::model_file_from_bytes(bytes, "checkpoint of trial " + key.substr(0, 12));
  } catch (const Error& e) {
    if (warning) {
      *warning = "trial " + key.substr(0, 12) + ": its checkpoint is damaged (" + e.what() +
                 "); the trial starts afresh";
    }
    return std::nullopt;
  }
}

std::string lost_lease_warning(const std::string& key, const std::string& where) {
  return "warning: trial " + key.substr(0, 12) + where +
         ": its lease passed to another worker meanwhile, so this run's result is not stored "
         "(the other run's is)";
}

}  // namespace anemone::sweeps
