// train, eval, predict and model (show, export): the dynamic network from the command line.
// Each command parses its options, calls the pipeline of analysis/pipeline.hpp (the same calls
// a sweep trial makes) and prints the result.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/analysis/train.hpp"
#include "anemone/logger/csv.hpp"
#include "anemone/logger/export.hpp"
#include "anemone/logger/recorder.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/schema/output_file.hpp"
#include "commands.hpp"

namespace anemone::cli {
namespace {

namespace an = anemone::analysis;

std::string fixed(double v, int digits) { return format_fixed(v, digits); }

// --exclude items; one naming a mission that is not among `missions` (a typo would otherwise
// exclude nothing, silently) is an Error.
std::vector<an::TimeRange> parse_exclusions(const std::vector<std::string>& items,
                                            const std::vector<std::string>& missions) {
  std::vector<an::TimeRange> out;
  out.reserve(items.size());
  for (const auto& item : items) {
    out.push_back(an::parse_time_range(item));
    const std::string& named = out.back().mission;
    if (!named.empty() && std::find(missions.begin(), missions.end(), named) == missions.end()) {
      std::string message = "--exclude ";
      message += item;
      message += ": mission '";
      message += named;
      message += "' is not one of --mission (";
      for (std::size_t i = 0; i < missions.size(); ++i) {
        if (i > 0) message += ", ";
        message += missions[i];
      }
      message += ")";
      throw Error(message);
    }
  }
  return out;
}

// ---- train -----------------------------------------------------------------------------------

struct TrainArgs {
  an::TrainOptionValues options;  // the model options of analysis::train_option_table()
  std::vector<std::string> missions;
  std::vector<std::string> exclude;
  std::string dataset;
  int threads = 1;
  bool resume = false;
  std::string warm_start;  // a model file to start from instead of a seeded initialization
  std::string out;
  std::string format = "binary";
  double checkpoint_every_s = 10.0;
  bool json = false;
  std::string seeds;  // --seeds LIST: an ensemble in one file
};

// "1-16", "1,3,5", "1-4,9": the seeds in order, each once; Error otherwise.
std::vector<std::uint64_t> parse_seed_list(const std::string& text) {
  std::vector<std::uint64_t> seeds;
  auto bad = [&] {
    return Error("--seeds: expected seeds like 1-16 or 1,3,5 (integers >= 0), got '" + text + "'");
  };
  std::stringstream items(text);
  std::string item;
  while (std::getline(items, item, ',')) {
    const auto dash = item.find('-', 1);
    const auto lo = parse_int(item.substr(0, dash));
    const auto hi = dash == std::string::npos ? lo : parse_int(item.substr(dash + 1));
    if (!lo || !hi || *lo < 0 || *hi < *lo) throw bad();
    if (*hi - *lo >= 10000)
      throw Error("--seeds: " + item + " is more than 10000 seeds (an ensemble of at most 10000)");
    for (std::int64_t v = *lo; v <= *hi; ++v) {
      const auto seed = static_cast<std::uint64_t>(v);
      if (std::find(seeds.begin(), seeds.end(), seed) != seeds.end())
        throw Error("--seeds: seed " + std::to_string(v) + " is listed twice");
      seeds.push_back(seed);
    }
  }
  if (seeds.empty()) throw bad();
  return seeds;
}

std::string checkpoint_path(const std::string& out) { return out + ".checkpoint"; }

// The model options, registered from the one table that sweep specs read too.
void add_model_options(CLI::App* cmd, an::TrainOptionValues& values) {
  for (const auto& info : an::train_option_table()) {
    const std::string name = info.name;
    const std::string flag = "--" + name;
    CLI::Option* option = nullptr;
    if (info.flag) {
      option = cmd->add_flag_function(
          flag, [&values, name](std::int64_t) { values[name] = "true"; }, info.help);
    } else if (info.repeatable) {
      option = cmd->add_option_function<std::vector<std::string>>(
          flag,
          [&values, name](const std::vector<std::string>& given) {
            // Each occurrence is a list itself (--clock a=source,b=receive); a name holding a
            // comma is quoted there ("a,b=source").
            std::vector<std::string> items;
            for (const auto& list : given) {
              for (auto& item : an::split_option_list(list)) items.push_back(std::move(item));
            }
            values[name] = an::join_option_list(items);
          },
          info.help);
    } else {
      option = cmd->add_option_function<std::string>(
          flag, [&values, name](const std::string& v) { values[name] = v; }, info.help);
      if (!info.default_value.empty()) option->default_str(info.default_value);
      if (!info.choices.empty()) option->check(CLI::IsMember(info.choices));
    }
    if (!info.type_name.empty()) option->type_name(info.type_name);
  }
}

void print_train_summary(const an::ModelFile& model, const an::TrainSummary& summary,
                         const std::string& out) {
  const an::DynamicNetwork network = model.network();
  if (model.trainer == an::TrainerKind::Online) {
    std::cout << "trained " << network.parameter_count() << " parameters online ("
              << an::to_string(model.online.variant) << ", eta " << format_double(model.online.eta)
              << ", " << summary.epochs_run << " passes, " << duration_text(summary.seconds)
              << "); model written to " << out << '\n';
    return;
  }
  const bool validated = summary.val_samples > 0;
  std::cout << "trained " << network.parameter_count()
            << " parameters: " << an::to_string(summary.status) << " after " << summary.epochs_run
            << " epochs (best " << summary.best_epoch << ", "
            << (validated ? "validation" : "training") << " loss " << fixed(summary.best_loss, 6)
            << "), " << duration_text(summary.seconds) << "; max |pole| "
            << fixed(network.max_pole_modulus(), 4) << "\n"
            << summary.message << "\nmodel written to " << out << '\n';
}

// "deep 0.100572, linear 0.367464, poles 0.357409": each recipe's mean held-out error, from
// analysis::recipe_choice_json (the log line of train and the line of model show).
std::string recipe_scores_text(const nlohmann::json& recipe) {
  std::string text;
  for (const auto& [name, score] : recipe["scores"].items()) {
    text.append(text.empty() ? "" : ", ")
        .append(name)
        .append(" ")
        .append(score["mean"].is_number() ? fixed(score["mean"].get<double>(), 6) : "-");
  }
  return text;
}

// "recipe deep: held-out error deep 0.1, linear 0.3, poles 0.3 (3 folds, 2.1 s)", or for a start
// choice "start: linear for depth, layers for heading (held-out error depth 0.2 / 0.3, ...)".
std::string choice_text(const nlohmann::json& recipe) {
  const std::string folds = std::to_string(recipe.value("folds", 0)) + " folds by " +
                            recipe.value("fold_kind", std::string("block"));
  const std::string seconds = recipe.contains("seconds")
                                  ? ", " + duration_text(recipe["seconds"].get<double>())
                                  : std::string();
  const std::string undecided = recipe.value("undecided", false)
                                    ? "; a candidate could not train on every fold, so linear"
                                    : "";
  if (recipe.value("choice", std::string("recipe")) != "start") {
    return "recipe " + recipe.value("chosen", std::string("linear")) + ": held-out error " +
           recipe_scores_text(recipe) + " (" + folds + seconds + ")" + undecided;
  }
  std::string text =
      "start (--linear-outputs " + recipe.value("linear_outputs", std::string()) + "):";
  const auto& scores = recipe["scores"];
  if (scores.contains("linear") && scores.contains("layers")) {
    for (const auto& [name, linear] : scores["linear"]["outputs"].items()) {
      const auto& layers = scores["layers"]["outputs"][name];
      auto f = [](const nlohmann::json& v) {
        return v.is_number() ? fixed(v.get<double>(), 6) : "-";
      };
      const bool keeps = !(layers.is_number() && linear.is_number() &&
                           layers.get<double>() < linear.get<double>());
      text += " " + name + " " + (keeps ? "linear" : "layers") + " (held-out error linear " +
              f(linear) + ", layers " + f(layers) + ");";
    }
    text.pop_back();
  }
  return text + " (" + folds + seconds + ")" + undecided;
}

// The stop signals as a training callback: SIGINT / SIGTERM stop after the current epoch, the
// first one's name kept in `stop_reason`.
an::EpochCallback stop_on_signal(logger::StopSignals& signals, std::string& stop_reason) {
  return [&](const an::EpochReport&, const an::TrainerState&) {
    if (stop_reason.empty()) stop_reason = signals.take();
    return stop_reason.empty();
  };
}

// An interrupted choice is an error: nothing is written, nothing to resume.
void refuse_interrupted_choice(const an::TrainResult& trained, const std::string& stop_reason) {
  if (trained.interrupted_choosing) {
    throw Error("training interrupted by " + stop_reason +
                " while choosing the recipe; nothing written (run the command again)");
  }
}

// Whether every member of an ensemble has the same parameters as the first (a seed that changed
// nothing: the linear start kept by every member, say), so that the ensemble is one model.
bool identical_members(const std::vector<an::ModelFile>& models) {
  return models.size() > 1 && std::all_of(models.begin() + 1, models.end(), [&](const auto& m) {
           return m.parameters.size() == models.front().parameters.size() &&
                  m.parameters == models.front().parameters;
         });
}

const char* const kIdenticalMembers =
    "the members are identical (every seed gave the same parameters: the linear start kept, "
    "nothing the seed draws mattered), so the ensemble is one model; train --linear-outputs or "
    "--init random gives the seeds something to vary";

// train --seeds: one model per seed on the same data, written as one ensemble file. No
// checkpoints (an interrupted ensemble is trained again); the baselines are fitted once.
void run_train_seeds(const Context& ctx, const TrainArgs& a) {
  if (a.resume) throw Error("--resume continues one model; --seeds trains an ensemble afresh");
  if (a.options.contains("seed")) throw Error("give either --seed or --seeds, not both");
  if (!a.warm_start.empty()) {
    throw Error("--warm-start starts one model from another; --seeds trains an ensemble afresh");
  }
  const std::vector<std::uint64_t> seeds = parse_seed_list(a.seeds);
  auto db = ctx.open_existing_db();
  logger::MissionStore store(db);
  // The data are read once; the recipe is chosen once, with the first seed, for every member,
  // and the baselines fitted once.
  std::optional<an::SequenceSet> loaded;
  std::vector<std::string> loaded_hashes;
  logger::StopSignals signals;
  std::string stop_reason;
  an::TrainRequest request;
  request.exclude = parse_exclusions(a.exclude, a.missions);
  request.missions = a.missions;
  request.threads = a.threads;
  request.load = [&](const an::DatasetSettings& settings, std::vector<std::string>& hashes) {
    if (!loaded) {
      loaded = an::load_sequences(store, a.missions, settings, a.dataset, &loaded_hashes,
                                  [&](const std::string& line) { ctx.log(line); });
    }
    hashes = loaded_hashes;
    return *loaded;
  };
  request.callbacks.log = [&](const std::string& line) { ctx.log(line); };
  request.callbacks.on_epoch = stop_on_signal(signals, stop_reason);
  request.on_choice = [&](const an::RecipeChoice& c) {
    ctx.log(choice_text(an::recipe_choice_json(c)));
  };
  std::vector<an::ModelFile> models;
  nlohmann::json members = nlohmann::json::array();
  an::RecipeChoice recipe;
  std::string baselines;
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    request.given = a.options;
    request.given["seed"] = std::to_string(seeds[i]);
    if (i > 0) {
      request.choice = &recipe;
      request.baselines = [&](const an::SequenceSet&) { return baselines; };
    }
    an::TrainResult trained = an::train(request);
    refuse_interrupted_choice(trained, stop_reason);
    const an::TrainSummary& summary = trained.summary;
    if (summary.status == an::TrainStatus::Interrupted) {
      throw Error("training interrupted by " + stop_reason + " in member " + std::to_string(i + 1) +
                  " of " + std::to_string(seeds.size()) +
                  "; nothing written (an ensemble is trained again from the start)");
    }
    if (i == 0) {
      recipe = trained.choice;
      baselines = trained.model.info["baselines"].get<std::string>();
    }
    ctx.log("member " + std::to_string(i + 1) + "/" + std::to_string(seeds.size()) + " (seed " +
            std::to_string(seeds[i]) + "): " + std::string(an::to_string(summary.status)) +
            ", best epoch " + std::to_string(summary.best_epoch) + ", loss " +
            fixed(summary.best_loss, 6) + ", " + duration_text(summary.seconds));
    nlohmann::json j = an::summary_to_json(summary);
    j["seed"] = seeds[i];
    j.erase("learning_curve");
    members.push_back(j);
    models.push_back(std::move(trained.model));
  }
  an::save_models(a.out, models, an::parse_archive_format(a.format));
  const bool identical = identical_members(models);
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& m : members) {
    if (!m["best_loss"].is_number()) continue;
    lo = std::min(lo, m["best_loss"].get<double>());
    hi = std::max(hi, m["best_loss"].get<double>());
  }
  if (models.size() > 1) {
    ctx.log(identical ? std::string("warning: ") + kIdenticalMembers
                      : "members' loss from " + fixed(lo, 6) + " to " + fixed(hi, 6));
  }
  if (a.json) {
    nlohmann::json j = {{"model", a.out},
                        {"ensemble", models.size()},
                        {"identical_members", identical},
                        {"parameters", models.front().network().parameter_count()},
                        {"members", members}};
    if (recipe.selected()) j["recipe"] = an::recipe_choice_json(recipe);
    print_json(j);
  } else {
    std::cout << "trained an ensemble of " << models.size() << " networks ("
              << models.front().network().parameter_count() << " parameters each, seeds " << a.seeds
              << "); eval and predict use the mean of their outputs; written to " << a.out << '\n';
  }
}

// "training 338 parameters (layers ...) on 4000 samples (1 segment(s)), 300 epochs max, ...".
std::string training_line(const an::ModelFile& model, const an::SequenceSet& data) {
  const an::DynamicNetwork network(model.spec);
  return "training " + std::to_string(network.parameter_count()) + " parameters (layers " +
         an::layers_text(model.spec) + ") on " + std::to_string(data.samples()) + " samples (" +
         std::to_string(data.segments()) + " segment(s)), " + std::to_string(model.options.epochs) +
         " epochs max" +
         (model.options.min_steps > 0
              ? " (at least " + std::to_string(model.options.min_steps) + " optimizer steps)"
              : std::string()) +
         (model.options.restarts > 1 && model.trainer == an::TrainerKind::Batch
              ? ", " + std::to_string(model.options.restarts) + " starts"
              : std::string()) +
         (model.options.cv_folds > 1 && model.trainer == an::TrainerKind::Batch
              ? ", epochs chosen over " + std::to_string(model.options.cv_folds) + " folds"
              : std::string()) +
         ", " +
         (model.trainer == an::TrainerKind::Online
              ? std::string("online")
              : std::string(an::to_string(model.options.optimizer))) +
         ", seed " + std::to_string(model.options.seed);
}

// "fold 1/3  epoch 12/300  loss 0.01  val 0.02 *  ETA 3 s": one progress line of the batch
// trainer, `epoch_seconds` the smoothed time per epoch.
std::string epoch_line(const an::EpochReport& r, double epoch_seconds) {
  return (r.folds > 1 ? (r.fold > 0 ? "fold " + std::to_string(r.fold) + "/" +
                                          std::to_string(r.folds) + "  "
                                    : std::string("final  "))
                      : std::string()) +
         (r.starts > 1
              ? "start " + std::to_string(r.start + 1) + "/" + std::to_string(r.starts) + "  "
              : std::string()) +
         "epoch " + std::to_string(r.epoch) + "/" + std::to_string(r.epochs) + "  loss " +
         fixed(r.train_loss, 6) + "  val " +
         (std::isfinite(r.val_loss) ? fixed(r.val_loss, 6) : "-") + (r.improved ? " *" : "  ") +
         "  ETA " + duration_text(epoch_seconds * (r.epochs - r.epoch));
}

void run_train(const Context& ctx, const TrainArgs& a) {
  if (a.out.empty()) throw Error("give --out MODEL");
  // Refused now, not after the training (a folder, a database, a journal).
  schema::check_output_file(a.out);
  schema::check_output_file(checkpoint_path(a.out));
  if (!a.seeds.empty()) return run_train_seeds(ctx, a);
  std::optional<an::ModelFile> from;
  if (!a.warm_start.empty()) from = an::load_model_file(a.warm_start);
  // The options are refused now, before a checkpoint or the data are read.
  (void)an::make_train_job(from ? an::warm_start_options(a.options, *from) : a.options);
  std::optional<an::ModelFile> checkpoint;
  if (a.resume && std::filesystem::exists(checkpoint_path(a.out))) {
    checkpoint = an::load_model_file(checkpoint_path(a.out));
    ctx.log("resuming from " + checkpoint_path(a.out) + " after epoch " +
            std::to_string(checkpoint->state.epoch));
  } else if (a.resume) {
    ctx.log("no checkpoint " + checkpoint_path(a.out) + " yet: starting afresh");
  }
  // An earlier run's checkpoint, when this run starts afresh: left in place, a later --resume
  // would continue that run, not this one; removed before the data are read, a typo in the
  // command would destroy it. It goes when this run writes its first checkpoint over it, or
  // when this run ends without one.
  bool stale_checkpoint = !a.resume && std::filesystem::exists(checkpoint_path(a.out));

  auto db = ctx.open_existing_db();
  logger::MissionStore store(db);
  logger::StopSignals signals;
  std::string stop_reason;
  an::TrainRequest request;
  request.given = a.options;
  request.exclude = parse_exclusions(a.exclude, a.missions);
  request.missions = a.missions;
  request.threads = a.threads;
  request.load = [&](const an::DatasetSettings& settings, std::vector<std::string>& hashes) {
    return an::load_sequences(store, a.missions, settings, a.dataset, &hashes,
                              [&](const std::string& line) { ctx.log(line); });
  };
  request.warm_start = from ? &*from : nullptr;
  request.resume = checkpoint ? &*checkpoint : nullptr;
  request.on_choice = [&](const an::RecipeChoice& c) {
    ctx.log(choice_text(an::recipe_choice_json(c)));
  };
  const an::ModelFile* training = nullptr;  // the model in its fit
  request.on_start = [&](const an::ModelFile& model, const an::SequenceSet& data,
                         const an::TrainOptionValues& options) {
    training = &model;
    if (from && !checkpoint) {
      ctx.log("warm start from " + a.warm_start + " (its parameters and normalization" +
              (options != a.options ? ", and its training options" : "") + ")");
    }
    ctx.log(training_line(model, data));
  };

  // SIGINT / SIGTERM (`signals`, above) stop the training after the current epoch, with a
  // checkpoint; the guard restores the signal mask however this function ends.
  const bool tty = isatty(STDERR_FILENO);
  auto last_checkpoint = std::chrono::steady_clock::now();
  auto last_line = std::chrono::steady_clock::time_point{};
  double epoch_seconds = 0;
  auto save_checkpoint = [&](const an::ModelFile& model, const an::TrainerState& state) {
    // Nothing to save online, nor during the random starts (TrainOptions::restarts: they run
    // again on a resume).
    if (model.trainer != an::TrainerKind::Batch || !state.started()) return;
    an::save_model_file(checkpoint_path(a.out), an::checkpoint_of(model, state));
    if (stale_checkpoint) {
      ctx.log("replaced " + checkpoint_path(a.out) +
              ", an earlier run's checkpoint, with this run's (--resume continues one)");
      stale_checkpoint = false;
    }
  };
  request.callbacks.log = [&](const std::string& line) { ctx.log(line); };
  const an::EpochCallback stop = stop_on_signal(signals, stop_reason);
  request.callbacks.on_epoch = [&](const an::EpochReport& r, const an::TrainerState& state) {
    const bool go_on = stop(r, state);
    if (!training) return go_on;  // the choice: no model yet
    const an::ModelFile& model = *training;
    epoch_seconds = r.epoch == 1 ? r.seconds : 0.8 * epoch_seconds + 0.2 * r.seconds;
    auto now = std::chrono::steady_clock::now();
    if (now - last_checkpoint > std::chrono::duration<double>(a.checkpoint_every_s) ||
        !stop_reason.empty()) {
      save_checkpoint(model, state);
      last_checkpoint = now;
    }
    if (model.trainer == an::TrainerKind::Batch && !ctx.quiet &&
        (tty || ctx.verbose || now - last_line > std::chrono::seconds(5) || r.epoch == r.epochs)) {
      last_line = now;
      std::cerr << (tty ? "\r" + epoch_line(r, epoch_seconds) + "   "
                        : epoch_line(r, epoch_seconds) + "\n")
                << std::flush;
    }
    return go_on;
  };
  an::TrainResult trained = an::train(request);
  refuse_interrupted_choice(trained, stop_reason);
  an::ModelFile& model = trained.model;
  const an::TrainSummary& summary = trained.summary;
  if (tty && !ctx.quiet && model.trainer == an::TrainerKind::Batch) std::cerr << '\n';
  if (summary.status == an::TrainStatus::NoData) {
    // An untrained network is not a model: write nothing (an earlier file at --out is kept).
    throw Error("nothing to train on: " + summary.message + "; " + a.out + " is not written");
  }
  save_checkpoint(model, model.state);
  if (stale_checkpoint) {
    std::filesystem::remove(checkpoint_path(a.out));
    ctx.log("removed " + checkpoint_path(a.out) +
            ", an earlier run's checkpoint (this run wrote none; --resume continues one)");
  }
  an::save_model_file(a.out, model, an::parse_archive_format(a.format));

  // A validation loss that never improved after the first epochs means the model is an early,
  // barely trained network: say so instead of printing a success.
  if (model.trainer == an::TrainerKind::Batch && summary.cv_epochs >= 0) {
    // The summary's message says what the folds chose; the usual notes judge a validation tail.
  } else if (model.trainer == an::TrainerKind::Batch && summary.best_start > 0) {
    ctx.log("note: random start " + std::to_string(summary.best_start) + " beat the " +
            std::string(an::to_string(model.options.init_kind)) +
            " start on the validation loss; the model is that network (docs/engine.md, Restarts)");
  } else if (model.trainer == an::TrainerKind::Batch && summary.best_epoch == 0 &&
             model.options.init_kind == an::InitKind::Linear && summary.epochs_run > 0) {
    ctx.log(std::string("note: no epoch beat the linear start on the ") +
            (summary.val_samples > 0 ? "validation" : "training") +
            " loss, so the model is the linear model (the layers' output stays zero; "
            "docs/engine.md, Initialization)");
  } else if (model.trainer == an::TrainerKind::Batch && summary.val_samples > 0 &&
             summary.best_epoch <= 3 && summary.epochs_run >= summary.best_epoch + 10) {
    ctx.log("warning: the validation loss never improved after epoch " +
            std::to_string(summary.best_epoch) + " of " + std::to_string(summary.epochs_run) +
            ", so the model is the epoch-" + std::to_string(summary.best_epoch) +
            " network; try a smaller --lr, a simpler architecture, or --val-fraction 0");
  }
  if (a.json) {
    nlohmann::json j = an::summary_to_json(summary);
    j["model"] = a.out;
    j["trainer"] = an::to_string(model.trainer);
    j["parameters"] = model.network().parameter_count();
    j["max_pole"] = model.network().max_pole_modulus();
    if (model.info.contains("online")) j["online"] = model.info["online"];
    if (model.info.contains("recipe")) j["recipe"] = model.info["recipe"];
    print_json(j);
  } else {
    print_train_summary(model, summary, a.out);
  }
  if (summary.status == an::TrainStatus::Interrupted) {
    throw Error("training interrupted by " + stop_reason +
                "; continue with the same command and --resume");
  }
}

// ---- eval ------------------------------------------------------------------------------------

struct EvalArgs {
  std::vector<std::string> models;  // one model, or the members of an ensemble
  std::vector<std::string> missions;
  std::vector<std::string> exclude;
  std::string dataset;
  std::string mode = "simulation";
  std::string horizon = "inf";
  std::optional<double> warmup;
  std::string predictor = "anchor";
  double past = 0.0;
  bool json = false;
  std::string predictions;
  double online_lr = an::OnlineOptions{}.eta;
  std::string online_variant = "recursive";
  bool trainer_loss = false;
};

// eval --trainer-loss: the batch trainer's own loss of `model` on `data`. The data are normalized
// by the model's normalization and split as train_batch() splits its training data (the last
// --val-fraction of the samples as the validation tail, the rest cut into windows); each part is
// scored by the trainer's loss (warm-up, horizon, initial state) with the trainer's evaluator, so
// on the model's own training data "validation" is bit for bit the loss its kept epoch was
// chosen on (the training summary's best_loss), and "train" that of the training windows (the
// selection figure when there is no validation tail).
nlohmann::json trainer_loss_json(const an::ModelFile& model, const an::SequenceSet& data) {
  if (model.trainer != an::TrainerKind::Batch)
    throw Error("--trainer-loss is the batch trainer's loss; this model was trained online");
  const an::DynamicNetwork network = model.network();
  const an::DataSplit split =
      an::split_data(an::normalized_sequences(data, model.normalization), model.options);
  std::vector<an::Sequence> windows;
  for (const auto& w : split.windows) {
    const an::Sequence& s = split.train[static_cast<std::size_t>(w.sequence)];
    windows.push_back(
        {s.inputs.middleRows(w.start, w.length), s.outputs.middleRows(w.start, w.length)});
  }
  auto loss = [&](const std::vector<an::Sequence>& parts) -> nlohmann::json {
    if (parts.empty()) return nullptr;
    const double v =
        an::sequence_loss(network, parts, model.options.loss(), 1, model.options.initial_state);
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
  };
  return {{"validation", loss(split.validation)},
          {"train", loss(windows)},
          {"selects_on", split.validation.empty() ? "train" : "validation"},
          {"val_fraction", model.options.val_fraction}};
}

void print_eval_text(const an::EvaluationReport& r) {
  std::cout << "horizon "
            << (std::isfinite(r.horizon_s) ? format_double(r.horizon_s) + " s" : "inf")
            << ", warm-up " << format_double(r.warmup_s) << " s, " << r.segments << " segment(s), "
            << r.windows << " window(s), " << r.samples << " evaluated samples\n";
  if (r.predictor == an::Predictor::Disturbance) {
    std::cout << "predictor disturbance: each window holds the model's error rate over the past "
              << format_double(r.past_s)
              << " s; arx is its k-step predictor from the measured past (docs/evaluation.md)\n";
  } else if (r.predictor == an::Predictor::InputDisturbance) {
    std::cout << "predictor input-disturbance: each window holds a constant on every input, "
                 "fitted to the past "
              << format_double(r.past_s)
              << " s; arx is its k-step predictor from the measured past (docs/evaluation.md)\n";
  }
  std::printf("%-14s %-10s %12s %9s %9s %12s\n", "model", "output", "RMSE", "NRMSE", "fit %",
              "max |e|");
  auto rows = [](const std::string& name, const std::vector<an::OutputReport>& outputs) {
    for (const auto& o : outputs) {
      std::printf("%-14s %-10s %12s %9s %9s %12s  %s\n", name.c_str(), o.channel.name.c_str(),
                  format_fixed(o.metrics.rmse, 4).c_str(), format_fixed(o.metrics.nrmse, 3).c_str(),
                  format_fixed(o.metrics.fit_pct, 1).c_str(),
                  format_fixed(o.metrics.max_abs, 4).c_str(), o.channel.unit.c_str());
    }
  };
  rows("network", r.outputs);
  for (const auto& b : r.baselines) rows(b.name, b.outputs);
  for (std::size_t i = 0; i < r.outputs.size(); ++i) {
    if (i < r.beaten_by.size() && !r.beaten_by[i].empty()) {
      std::string names;
      for (const auto& n : r.beaten_by[i]) names += (names.empty() ? "" : ", ") + n;
      std::cout << "FLAG: on " << r.outputs[i].channel.name
                << " the network loses to the naive baseline(s) " << names << '\n';
    }
  }
}

// A model evaluated on a mission it was trained on measures its fit, not its prediction: warn,
// unless the training left part of that mission out (a fold's held-out block).
void warn_training_missions(const Context& ctx, const an::ModelFile& model,
                            const std::vector<std::string>& missions) {
  const auto trained = model.info.value("missions", std::vector<std::string>{});
  const bool excluded = !model.info.value("exclude", nlohmann::json::array()).empty();
  for (const auto& m : missions) {
    if (!excluded && std::find(trained.begin(), trained.end(), m) != trained.end()) {
      ctx.log("warning: the model was trained on mission '" + m +
              "': these are training-data figures, not a test; evaluate on a held-out mission");
    }
  }
}

void run_eval(const Context& ctx, const EvalArgs& a) {
  // Several models form an ensemble: the reported output is the mean of theirs. Averaging
  // commutes with the additive anchoring of a finite horizon (mean(y_m - y_m(k0)) + y(k0) is the
  // mean of the anchored outputs), so the protocol runs once on the mean. In prediction mode each
  // model adapts online on its own, as it would alone. Baselines come from the first model.
  std::vector<an::ModelFile> models = an::load_ensemble(a.models);
  const an::ModelFile& model = models.front();
  if (a.trainer_loss && models.size() > 1)
    throw Error("--trainer-loss measures one model, not an ensemble");
  warn_training_missions(ctx, model, a.missions);
  auto db = ctx.open_existing_db();
  logger::MissionStore store(db);
  const an::SequenceSet data =
      an::exclude_time(an::load_sequences(store, a.missions, model.dataset, a.dataset),
                       parse_exclusions(a.exclude, a.missions));
  if (data.segments() == 0) throw Error("nothing to evaluate: every sample is excluded");
  an::OnlineOptions online;
  online.eta = a.online_lr;
  online.variant = an::parse_online_variant(a.online_variant);
  online.validate();
  const an::EvalMode mode = an::parse_eval_mode(a.mode);
  // Each member's output once: the ensemble is their mean (as model_output averages them), and
  // with several members each one is also evaluated alone, for the spread.
  std::vector<std::vector<an::Matrix>> outputs;
  outputs.reserve(models.size());
  for (const auto& m : models)
    outputs.push_back(an::model_output({m}, data, mode, online, a.warmup));
  const double horizon_s = an::parse_horizon(a.horizon);
  const an::Predictor predictor = an::parse_predictor(a.predictor);
  if (predictor != an::Predictor::Anchor && !std::isfinite(horizon_s)) {
    throw Error("--predictor " + an::to_string(predictor) +
                " predicts windows: give a finite --horizon");
  }
  if (predictor == an::Predictor::InputDisturbance && mode != an::EvalMode::Simulation) {
    throw Error("--predictor input-disturbance re-simulates the model: it needs --mode simulation");
  }
  std::vector<an::EvaluationReport> members;
  if (models.size() > 1) {
    for (std::size_t i = 0; i < models.size(); ++i) {
      members.push_back(an::evaluate_output(models[i], data, outputs[i], horizon_s, a.warmup, true,
                                            predictor, a.past));
    }
  }
  const std::vector<an::Matrix> predicted = an::ensemble_mean(std::move(outputs));
  const an::EvaluationReport report = an::evaluate_output(
      model, data, predicted, horizon_s, a.warmup, true, predictor, a.past, &models);
  const nlohmann::json trainer_loss =
      a.trainer_loss ? trainer_loss_json(model, data) : nlohmann::json();

  if (!a.predictions.empty()) {
    an::ProtocolOptions protocol;
    protocol.rate_hz = data.rate_hz;
    protocol.horizon_s = horizon_s;
    protocol.warmup_s = report.warmup_s;
    protocol.predictor = predictor;
    protocol.past_s = a.past;
    std::vector<bool> is_angle;
    for (const auto& c : data.output_channels) is_angle.push_back(c.is_angle);
    const auto simulator =
        protocol.input_disturbance() ? an::make_window_simulator(models, data, a.warmup) : nullptr;
    auto applied =
        an::apply_protocol(data.outputs, predicted, protocol, true, simulator.get(), is_angle);
    std::vector<std::string> names;
    for (const auto& c : data.output_channels) names.push_back(c.name);
    std::vector<std::string> input_names;
    for (const auto& c : data.input_channels) input_names.push_back(c.name);
    std::vector<std::int64_t> ids;
    for (std::size_t s = 0; s < data.segments(); ++s) ids.push_back(static_cast<std::int64_t>(s));
    logger::write_output(a.predictions, [&](std::ostream& out) -> std::int64_t {
      an::write_predictions_csv(out, names, ids, data.start_s, data.rate_hz, data.outputs, applied,
                                input_names);
      return 0;
    });
  }
  if (a.json) {
    auto j = nlohmann::json::parse(an::report_to_json(report));
    j["model"] = a.models.front();
    j["models"] = a.models;
    j["missions"] = a.missions;
    j["mode"] = a.mode;
    if (a.trainer_loss) j["trainer_loss"] = trainer_loss;
    if (!members.empty()) {
      nlohmann::json list = nlohmann::json::array();
      for (const auto& m : members)
        list.push_back(nlohmann::json::parse(an::report_to_json(m))["outputs"]);
      j["members"] = list;
      j["identical_members"] = identical_members(models);
    }
    print_json(j);
  } else {
    if (models.size() > 1) {
      std::cout << "network: the mean of " << models.size() << " models (baselines from "
                << a.models.front() << ")\n";
      if (identical_members(models)) std::cout << "note: " << kIdenticalMembers << '\n';
    }
    print_eval_text(report);
    if (a.trainer_loss) {
      auto text = [](const nlohmann::json& v) {
        return v.is_number() ? fixed(v.get<double>(), 6) : std::string("-");
      };
      std::cout << "trainer loss (normalized MSE as the batch trainer scores it, val-fraction "
                << format_double(model.options.val_fraction) << "): validation tail "
                << text(trainer_loss["validation"]) << ", training windows "
                << text(trainer_loss["train"]) << "; the kept epoch is chosen on the "
                << (trainer_loss["selects_on"] == "validation" ? "validation tail"
                                                               : "training windows")
                << '\n';
    }
    if (!members.empty()) {
      for (std::size_t o = 0; o < report.outputs.size(); ++o) {
        double lo = INFINITY, hi = -INFINITY;
        std::string each;
        for (const auto& m : members) {
          const double r = m.outputs[o].metrics.rmse;
          lo = std::min(lo, r);
          hi = std::max(hi, r);
          each += (each.empty() ? "" : " ") + fixed(r, 4);
        }
        std::cout << "members' " << report.outputs[o].channel.name << " RMSE: " << each
                  << " (spread " << fixed(lo, 4) << " to " << fixed(hi, 4) << "; ensemble "
                  << fixed(report.outputs[o].metrics.rmse, 4) << ")\n";
      }
    }
  }
}

// ---- predict ---------------------------------------------------------------------------------

struct PredictArgs {
  std::vector<std::string> models;  // one model, or the members of an ensemble
  std::string mission;
  std::string controls;
  std::string out;
};

void run_predict(const Context& ctx, const PredictArgs& a) {
  std::vector<an::ModelFile> models = an::load_ensemble(a.models);
  const an::DatasetSettings& settings = models.front().dataset;
  an::SequenceSet data;
  // The controls file's own time_s, when it has one, is written back unchanged.
  std::vector<std::string> file_times;
  if (!a.mission.empty()) {
    auto db = ctx.open_existing_db();
    logger::MissionStore store(db);
    data = an::load_sequences(store, {a.mission}, settings);
  } else {
    data = an::read_controls_csv(a.controls, settings, &file_times);
  }
  // From a mission, an observer model tracks the measured outputs over eval's default warm-up;
  // a controls file has no outputs to track.
  auto predicted = an::model_output(models, data, an::EvalMode::Simulation, {},
                                    a.mission.empty() ? std::optional<double>(0.0) : std::nullopt);
  logger::write_output(a.out, [&](std::ostream& out) -> std::int64_t {
    an::write_simulation_csv(out, settings, data, predicted, file_times);
    return 0;
  });
  ctx.log("predicted " + std::to_string(data.samples()) + " samples into " + a.out);
}

// ---- model show / export ---------------------------------------------------------------------

void show_one_model(const std::string& path, const an::ModelFile& model);

void show_model(const std::string& path, bool json) {
  const std::vector<an::ModelFile> models = an::load_models(path);
  if (json) {
    if (models.size() == 1) return print_json(an::model_to_json(models.front(), true));
    nlohmann::json members = nlohmann::json::array();
    for (const auto& m : models) members.push_back(an::model_to_json(m, true));
    return print_json({{"ensemble", models.size()}, {"members", members}});
  }
  if (models.size() > 1) {
    std::cout << path << ": an ensemble of " << models.size()
              << " models (eval and predict use the mean of their outputs)\n";
  }
  for (std::size_t i = 0; i < models.size(); ++i) {
    if (models.size() > 1) {
      std::cout << "\nmember " << i + 1 << " of " << models.size() << " (seed "
                << models[i].options.seed << ")\n";
    }
    show_one_model(path, models[i]);
  }
}

void show_one_model(const std::string& path, const an::ModelFile& model) {
  nlohmann::json j = an::model_to_json(model, true);
  const auto& settings = model.dataset;
  auto list = [](const nlohmann::json& items, std::size_t shorten) {
    std::string text;
    for (const auto& item : items) {
      std::string s = item.get<std::string>();
      if (shorten && s.size() > shorten) s = s.substr(0, shorten);
      text += (text.empty() ? "" : ", ") + s;
    }
    return text.empty() ? std::string("-") : text;
  };
  std::cout << "model " << path << "\n  inputs:  ";
  for (const auto& n : settings.inputs) std::cout << n << ' ';
  std::cout << "\n  outputs: ";
  for (const auto& n : settings.outputs) std::cout << n << ' ';
  std::cout << "\n  trained on mission(s) " << list(j["missions"], 0) << " (dataset(s) "
            << list(j["datasets"], 12) << ")";
  if (!j["exclude"].empty()) std::cout << ", excluding " << list(j["exclude"], 0);
  std::cout << "\n  rate " << format_double(settings.rate_hz) << " Hz, max gap "
            << format_double(settings.max_gap_s) << " s, horizon "
            << (j["horizon_s"].is_number() ? format_double(j["horizon_s"].get<double>()) + " s"
                                           : std::string("inf"))
            << ", trainer " << j["trainer"].get<std::string>() << "\n  "
            << j["parameters"].get<long long>() << " parameters, max |pole| "
            << fixed(j["max_pole"].get<double>(), 4)
            << "\n  layers (train --layers): " << j["layers_spec"].get<std::string>() << '\n';
  if (j["linear_outputs"].is_array() &&
      j["linear_outputs"].size() < j["dataset"]["outputs"].size()) {
    std::string names;
    for (const auto& name : j["linear_outputs"])
      names.append(names.empty() ? "" : ",").append(name.get<std::string>());
    std::cout << "  linear start for: " << (names.empty() ? "none" : names)
              << " (the other outputs from the layers' random draw; train --linear-outputs)\n";
  }
  if (j["recipe"].is_object() && j["recipe"].value("selected", false)) {
    std::cout << "  chosen by cross-validation: " << choice_text(j["recipe"]) << "\n";
    for (const auto& [name, score] : j["recipe"]["scores"].items()) {
      std::string folds;
      for (const auto& e : score["folds"]) {
        folds.append(folds.empty() ? "" : " ")
            .append(e.is_number() ? fixed(e.get<double>(), 6) : "-");
      }
      std::cout << "    " << name << " per fold: " << folds << '\n';
    }
  }
  int index = 0;
  bool in_bypass = false;
  for (const auto& layer : j["layers"]) {
    if (layer["bypass"].get<bool>() && !in_bypass) {
      std::cout << "  bypass (summed with the layers' output; --init linear's linear path):\n";
      in_bypass = true;
      index = 0;  // its layers are numbered from 0, as in --layers after the '+'
    }
    std::cout << "  " << (in_bypass ? "bypass layer " : "layer ") << index++ << ": "
              << layer["neurons"].get<int>() << " neurons, P=" << layer["P"].get<int>()
              << " Q=" << layer["Q"].get<int>() << ", " << layer["activation"].get<std::string>()
              << (layer["bias"].get<bool>() ? "" : ", no bias")
              << (layer["single_input"].get<bool>() ? ", single-input" : "") << '\n';
    int n = 0;
    for (const auto& neuron : layer["neuron"]) {
      std::cout << "    neuron " << n++ << ": g=" << fixed(neuron["g"].get<double>(), 4) << " b=[";
      for (const auto& b : neuron["b"]) std::cout << ' ' << fixed(b.get<double>(), 4);
      std::cout << " ] a=[";
      for (const auto& v : neuron["a"]) std::cout << ' ' << fixed(v.get<double>(), 4);
      std::cout << " ] |poles|=[";
      for (const auto& p : neuron["poles"]) std::cout << ' ' << fixed(p["abs"].get<double>(), 4);
      std::cout << " ]\n";
    }
  }
  if (j["training"].is_object()) {
    const auto& t = j["training"];
    std::cout << "  training: " << t["status"].get<std::string>() << ", "
              << t["epochs_run"].get<int>() << " epochs, best " << t["best_epoch"].get<int>()
              << ", " << duration_text(t["seconds"].get<double>()) << '\n';
  }
}

void register_model_commands(CLI::App& app, Context& ctx) {
  // train
  static TrainArgs t;
  auto* train = app.add_subcommand(
      "train",
      "Train a dynamic neural network (IIR neurons, the paper's model) on synchronized "
      "missions, by backpropagation through time (or --trainer online, the paper's algorithm); "
      "checkpoints to MODEL.checkpoint as it goes");
  train->add_option("--mission", t.missions, "Training mission (repeatable)")->required();
  add_model_options(train, t.options);
  train
      ->add_option("--exclude", t.exclude,
                   "[MISSION=]START:END: leave this stretch of mission time (time_s, seconds; "
                   "-inf and inf allowed) out of the training data, like a gap; repeatable")
      ->type_name("RANGE");
  train->add_option("--dataset", t.dataset,
                    "Use this stored dataset (hash or prefix) of the mission");
  train->add_option("--threads", t.threads, "Worker threads (results do not depend on it)");
  train->add_flag("--resume", t.resume,
                  "Continue from MODEL.checkpoint (the same missions and data are required)");
  train
      ->add_option("--warm-start", t.warm_start,
                   "Start from this model's parameters and normalization (the same architecture) "
                   "instead of a seeded initialization: retraining on new missions")
      ->type_name("MODEL")
      ->check(CLI::ExistingFile);
  train->add_option("--out", t.out, "Model file to write")->required()->type_name("MODEL");
  train->add_option("--format", t.format, "Archive format of the model file")
      ->check(CLI::IsMember({"binary", "text", "xml"}));
  train->add_option("--checkpoint-every", t.checkpoint_every_s, "Seconds between checkpoints");
  train->add_flag("--json", t.json, "Print the training summary as JSON");
  train
      ->add_option("--seeds", t.seeds,
                   "Train one network per seed (1-16, 1,3,5) on the same data and write them as "
                   "one ensemble file: eval, predict, report and model show read it")
      ->type_name("LIST");
  train->callback([&ctx] {
    // A usage error (exit 2), as CLI11 reports its own conflicts.
    if (t.options.contains("layers")) {
      for (const char* name : an::kReplacedByLayers) {
        if (t.options.contains(name)) {
          throw CLI::ValidationError(std::string("--layers gives every layer explicitly and "
                                                 "cannot be combined with --") +
                                     name);
        }
      }
    }
    run_train(ctx, t);
  });

  // eval
  static EvalArgs e;
  auto* eval = app.add_subcommand(
      "eval",
      "Evaluate a model on a mission beside the hold, training-mean and ARX baselines: RMSE, "
      "NRMSE, fit %, max error per output (docs/evaluation.md)");
  eval->add_option("--model", e.models,
                   "Model file; repeat it for an ensemble: the mean of the models' outputs in "
                   "physical units (same channels and dataset settings; baselines from the first)")
      ->required()
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  eval->add_option("--mission", e.missions, "Test mission (repeatable)")->required();
  eval->add_option("--exclude", e.exclude,
                   "[MISSION=]START:END: leave this stretch of mission time out of the test "
                   "data (as train --exclude); repeatable")
      ->type_name("RANGE");
  eval->add_option("--dataset", e.dataset, "Use this stored dataset of the mission");
  eval->add_option("--mode", e.mode,
                   "simulation: free run, parameters frozen; prediction: the model adapts online "
                   "to the measured outputs as it steps through the mission (the paper's first "
                   "phase), each sample predicted before its update")
      ->check(CLI::IsMember({"simulation", "prediction"}));
  eval->add_option("--online-lr", e.online_lr, "Prediction mode: learning rate eta (eq. 10)");
  eval->add_option("--online-variant", e.online_variant,
                   "Prediction mode: truncated (the paper) or recursive (exact sensitivities)")
      ->check(CLI::IsMember({"truncated", "recursive"}));
  eval->add_option("--horizon", e.horizon,
                   "inf: whole segments; SECONDS: consecutive windows, anchored at their start");
  eval->add_option("--warmup", e.warmup,
                   "Seconds at the start of each segment excluded from every metric (default: 5 "
                   "grid samples)");
  eval->add_option("--predictor", e.predictor,
                   "anchor: each window is the free run anchored at its measured start; "
                   "disturbance: also the model's error rate over the past --past seconds, "
                   "fitted by least squares, held over the window (offset-free, as MPC uses a "
                   "model; ARX then predicts from the measured past; docs/evaluation.md); "
                   "input-disturbance: a constant added to each input, fitted to the past "
                   "--past seconds by re-simulating the model, held over the window (what an "
                   "autopilot cancels shows as thrust that turns nothing)")
      ->check(CLI::IsMember({"anchor", "disturbance", "input-disturbance"}));
  eval->add_option("--past", e.past,
                   "--predictor disturbance or input-disturbance: seconds of measured past "
                   "fitted at each window start (default 0: the horizon)");
  eval->add_flag("--json", e.json, "Print one JSON document");
  eval->add_flag("--trainer-loss", e.trainer_loss,
                 "Also the batch trainer's loss on this data, split as the trainer splits its "
                 "training data: the validation tail (what the kept epoch is chosen on) and the "
                 "training windows, in the model's normalization");
  eval->add_option("--export-predictions", e.predictions,
                   "CSV: segment,time_s,warmup,<channel>,<channel>_model per sample (and "
                   "<channel>_disturbance with --predictor disturbance, <input>_disturbance "
                   "with input-disturbance)");
  eval->callback([&ctx] { run_eval(ctx, e); });

  // predict
  static PredictArgs p;
  auto* predict = app.add_subcommand(
      "predict", "Drive the model with control inputs alone (a simulator of the vehicle)");
  predict
      ->add_option("--model", p.models,
                   "Model file; repeat it for an ensemble: the mean of the models' outputs "
                   "(same channels and dataset settings)")
      ->required()
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  auto* pm = predict->add_option("--mission", p.mission, "Take the controls of this mission");
  auto* pc = predict->add_option("--controls", p.controls,
                                 "CSV with a header naming the model's inputs, one row per sample");
  pm->excludes(pc);
  predict->add_option("--out", p.out, "Output CSV")->required();
  predict->callback([&ctx] {
    if (p.mission.empty() && p.controls.empty())
      throw CLI::RequiredError("--mission or --controls");
    run_predict(ctx, p);
  });

  // model show / export
  auto* model = app.add_subcommand("model", "Inspect and export model files");
  model->require_subcommand(1);
  static std::string show_path;
  static bool show_json = false;
  auto* show = model->add_subcommand(
      "show", "Architecture, parameter count, coefficients, poles per neuron, training summary");
  show->add_option("MODEL", show_path, "Model file")->required();
  show->add_flag("--json", show_json, "Print one JSON document");
  show->callback([] { show_model(show_path, show_json); });
  static std::string export_path, export_out, export_format = "json";
  auto* exp = model->add_subcommand("export", "Write the whole model as JSON");
  exp->add_option("MODEL", export_path, "Model file")->required();
  exp->add_option("--format", export_format, "json")->check(CLI::IsMember({"json"}));
  exp->add_option("--out", export_out, "Output file ('-' for standard output)")->required();
  exp->callback([] {
    an::ModelFile m = an::load_model_file(export_path);
    const std::string text = an::model_to_json(m, true).dump(2) + "\n";
    std::error_code ec;
    if (std::filesystem::equivalent(export_out, export_path, ec)) {
      // Writing over the model it reads destroyed it (found by a hostile-input probe).
      throw Error("--out " + export_out + " is the model file itself: give another file");
    }
    logger::write_output(export_out, [&](std::ostream& out) -> std::int64_t {
      out << text;
      return 0;
    });
  });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(60, register_model_commands);

}  // namespace anemone::cli
