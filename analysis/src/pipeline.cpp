#include "anemone/analysis/pipeline.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "anemone/analysis/linear_init.hpp"
#include "anemone/analysis/random.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::analysis {

// ---- Data ------------------------------------------------------------------------------------

SequenceSet load_sequences(logger::MissionStore& store, const std::vector<std::string>& missions,
                           const DatasetSettings& settings, const std::string& dataset_hash,
                           std::vector<std::string>* hashes,
                           const std::function<void(const std::string&)>& log) {
  if (missions.empty()) throw Error("no mission given (--mission NAME)");
  for (std::size_t i = 0; i < missions.size(); ++i) {
    // Read twice, its samples would count twice (and a validation tail copy training data).
    if (std::find(missions.begin(), missions.begin() + static_cast<std::ptrdiff_t>(i),
                  missions[i]) != missions.begin() + static_cast<std::ptrdiff_t>(i))
      throw Error("mission '" + missions[i] + "' is named twice: give each mission once");
  }
  if (!dataset_hash.empty() && missions.size() > 1) {
    throw Error("--dataset names one dataset: give exactly one --mission with it");
  }
  SequenceSet all;
  for (const auto& name : missions) {
    auto mission = store.get_mission(name);
    logger::Dataset dataset;
    if (!dataset_hash.empty()) {
      dataset = logger::load_dataset(store, mission, dataset_hash);
    } else {
      if (!(settings.rate_hz > 0)) throw Error("give --rate HZ (or --dataset HASH)");
      dataset = logger::synchronize(store, mission, settings.sync_options());
      logger::save_dataset(store, mission, dataset);
    }
    if (hashes) hashes->push_back(dataset.hash);
    if (log) {
      log("mission " + name + ": dataset " + dataset.hash.substr(0, 12) + ", " +
          std::to_string(dataset.segments.size()) + " segment(s), " +
          std::to_string(dataset.samples()) + " samples at " + format_double(dataset.rate_hz) +
          " Hz");
    }
    all.append(extract_sequences(dataset, settings.inputs, settings.outputs));
  }
  return all;
}

namespace {

double parse_seconds(std::string_view text, std::string_view what) {
  if (text == "inf") return std::numeric_limits<double>::infinity();
  if (text == "-inf") return -std::numeric_limits<double>::infinity();
  auto v = parse_double(text);
  if (!v || std::isnan(*v)) {
    throw Error(std::string(what) + ": expected seconds, inf or -inf, got '" + std::string(text) +
                "'");
  }
  return *v;
}

std::string seconds_text(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return format_double(v);
}

}  // namespace

TimeRange parse_time_range(std::string_view text) {
  const std::string what = "--exclude '" + std::string(text) + "'";
  TimeRange range;
  std::string_view times = text;
  if (auto eq = text.rfind('='); eq != std::string_view::npos) {
    range.mission = std::string(text.substr(0, eq));
    times = text.substr(eq + 1);
    if (range.mission.empty()) throw Error(what + ": the mission before '=' is empty");
  }
  const auto colon = times.find(':');
  if (colon == std::string_view::npos) {
    throw Error(what + ": expected [MISSION=]START:END in seconds of mission time");
  }
  range.start_s = parse_seconds(times.substr(0, colon), what);
  range.end_s = parse_seconds(times.substr(colon + 1), what);
  if (!(range.start_s < range.end_s)) throw Error(what + ": START must be before END");
  return range;
}

std::string to_string(const TimeRange& range) {
  return (range.mission.empty() ? "" : range.mission + "=") + seconds_text(range.start_s) + ":" +
         seconds_text(range.end_s);
}

SequenceSet exclude_time(const SequenceSet& set, const std::vector<TimeRange>& ranges) {
  if (ranges.empty()) return set;
  SequenceSet out;
  out.rate_hz = set.rate_hz;
  out.input_channels = set.input_channels;
  out.output_channels = set.output_channels;
  for (std::size_t s = 0; s < set.segments(); ++s) {
    const Index n = set.inputs[s].rows();
    auto excluded = [&](Index k) {
      const double t = logger::grid_time_s(set.start_s[s], set.rate_hz, k);
      for (const auto& r : ranges) {
        if ((r.mission.empty() || r.mission == set.mission[s]) && t >= r.start_s && t < r.end_s)
          return true;
      }
      return false;
    };
    Index k = 0;
    while (k < n) {
      while (k < n && excluded(k)) ++k;
      const Index begin = k;
      while (k < n && !excluded(k)) ++k;
      if (k > begin) {
        out.inputs.push_back(set.inputs[s].middleRows(begin, k - begin));
        out.outputs.push_back(set.outputs[s].middleRows(begin, k - begin));
        out.start_s.push_back(logger::grid_time_s(set.start_s[s], set.rate_hz, begin));
        out.mission.push_back(set.mission[s]);
      }
    }
  }
  return out;
}

// ---- The option table ------------------------------------------------------------------------

namespace {

enum class Kind {
  Int,
  IntOrAuto,
  Seed,
  Number,
  Seconds,
  Horizon,
  Choice,
  Names,
  Sizes,
  Layers,
  Clock,
  Flag
};

struct OptionDef {
  TrainOptionInfo info;
  Kind kind;
};

std::string int_text(auto v) { return std::to_string(v); }

// The deep recipe (docs/engine.md, Recipes): bench/cascaded_tanks.sh's network and schedule, with
// a cap in steps; "N" in the layers stands for the number of outputs.
const std::vector<std::pair<std::string, std::string>>& deep_recipe_items() {
  static const std::vector<std::pair<std::string, std::string>> items = {
      {"init", "random"},
      {"layers", "16:2:2:tanh,16:2:2:tanh,N:2:2:tanh,N:0:0:identity"},
      {"window", "400"},
      {"batch-windows", "1"},
      {"epochs", "3000"},
      {"patience", "500"},
      {"max-steps", std::to_string(kDeepRecipeMaxSteps)},
      {"cv-folds", "3"}};
  return items;
}

std::string deep_recipe_text() {
  std::string text;
  for (const auto& [name, value] : deep_recipe_items()) {
    text.append(text.empty() ? "--" : " --").append(name).append(" ").append(value);
  }
  return text;
}

const std::vector<OptionDef>& option_defs() {
  static const std::vector<OptionDef> defs = [] {
    const TrainOptions t;
    const OnlineOptions o;
    auto def = [](std::string name, std::string type, std::string value, std::string help,
                  Kind kind, std::vector<std::string> choices = {}) {
      OptionDef d;
      d.info.name = std::move(name);
      d.info.type_name = std::move(type);
      d.info.default_value = std::move(value);
      d.info.help = std::move(help);
      d.info.choices = std::move(choices);
      d.info.flag = kind == Kind::Flag;
      d.info.repeatable = kind == Kind::Clock;
      d.kind = kind;
      return d;
    };
    return std::vector<OptionDef>{
        // dataset
        def("inputs", "LIST", "tau_x,tau_z,tau_N", "Input (control) channels", Kind::Names),
        def("outputs", "LIST", "depth,heading",
            "Output (state) channels; NAME_rate channels are derived by the synchronizer",
            Kind::Names),
        def("rate", "HZ", "0", "Grid rate of the synchronized data in Hz (0: --dataset's)",
            Kind::Number),
        def("clock", "STREAM=CLOCK", "",
            "STREAM=receive|source, repeatable (default: docs/sync.md)", Kind::Clock),
        def("max-gap", "SECONDS", "",
            "Gap in seconds that splits segments (default: 1 s, at least 3 grid periods)",
            Kind::Number),
        // architecture
        def("P", "INT", "2", "Feedback (denominator) order of every neuron's IIR filter",
            Kind::Int),
        def("Q", "INT", "2", "Feed-forward (numerator) order of every neuron's IIR filter",
            Kind::Int),
        def("hidden", "LIST", "16", "Hidden layer sizes, e.g. 16 or 16,8", Kind::Sizes),
        def("layers", "SPEC", "",
            "Every layer explicitly, input to output: comma-separated "
            "NEURONS:P:Q[:tanh|identity][:nobias][:single] (tanh by default, the last layer "
            "identity; single: one single-input neuron per input; the last layer has one "
            "neuron per output), e.g. a Wiener-Hammerstein stack "
            "8:2:2:identity,16:0:0:tanh,8:2:2:identity,1:0:0:identity. Replaces --hidden, --P, "
            "--Q, --input-layer, --output-activation and --no-bias",
            Kind::Layers),
        def("input-layer", "KIND", "pass",
            "dynamic: one single-input dynamic neuron per input (the paper); pass: none",
            Kind::Choice, {"dynamic", "pass"}),
        def("output-activation", "F", "identity", "identity or tanh", Kind::Choice,
            {"identity", "tanh"}),
        def("no-bias", "", "false", "Neurons without bias", Kind::Flag),
        // training
        def("horizon", "SECONDS", "inf",
            "inf: simulation error over whole windows; SECONDS: the anchored-window loss that "
            "`eval --horizon SECONDS` measures",
            Kind::Horizon),
        def("trainer", "KIND", "batch",
            "batch: BPTT with Adam or L-BFGS (default); online: the paper's per-sample "
            "algorithm, --epochs passes",
            Kind::Choice, {"batch", "online"}),
        def("online-lr", "ETA", format_double(o.eta), "Online trainer: learning rate eta (eq. 10)",
            Kind::Number),
        def("online-variant", "KIND", "recursive",
            "Online trainer: truncated (the paper) or recursive (exact sensitivities)",
            Kind::Choice, {"truncated", "recursive"}),
        def("init", "KIND", "",
            "How training starts: linear (the batch trainer's default: the best linear model "
            "of the training data in a linear bypass, the layers' output at zero; "
            "docs/engine.md) or random (every parameter drawn from --seed; the online "
            "trainer's default)",
            Kind::Choice, {"linear", "random"}),
        def("initial-state", "KIND", "",
            "Filter state at the start of each window and evaluated segment: observer (the "
            "default with --init linear: the linear bypass tracks the measured outputs over the "
            "warm-up, docs/engine.md) or zero",
            Kind::Choice, {"observer", "zero"}),
        def("linear-epochs", "INT", int_text(t.linear_epochs),
            "--init linear: L-BFGS iterations refining the ARX fit on the training loss "
            "(output error; 0: the ARX fit as it is)",
            Kind::Int),
        def("layer-poles", "KIND", t.linear_poles ? "linear" : "random",
            "--init linear: the layers' dynamic neurons start with the linear model's dominant "
            "poles (linear) or their random draw (random); docs/engine.md, Initialization",
            Kind::Choice, {"random", "linear"}),
        def("linear-outputs", "all|none|CHANNELS", "all",
            "--init linear: the outputs that start from the linear model (a comma list of "
            "--outputs); the others start from the layers' random draw, their linear path "
            "silent (the layers recipe: none; docs/engine.md, Initialization); auto: train "
            "chooses per output between the linear start and the layers alone by "
            "cross-validation, leaving one mission or segment out (docs/engine.md, Choices; "
            "measured, not the default)",
            Kind::Names),
        def("optimizer", "KIND", "adam", "adam or lbfgs", Kind::Choice, {"adam", "lbfgs"}),
        def("lr", "NUMBER", format_double(t.lr), "Adam step size", Kind::Number),
        def("epochs", "INT|auto", int_text(t.epochs),
            "Maximum epochs (early stopping may end sooner); auto: " + int_text(t.epochs) +
                " epochs but at least " + int_text(kAutoMinSteps) +
                " optimizer steps (one per batch of windows), so that short data trains as long "
                "as long data",
            Kind::IntOrAuto),
        def("restarts", "N", int_text(t.restarts),
            "Batch trainer: starts trained, the one best on the validation tail kept: the --init "
            "start and N - 1 random starts (docs/engine.md, Restarts)",
            Kind::Int),
        def("window", "SAMPLES", int_text(t.window), "Training window length in samples",
            Kind::Int),
        def("train-warmup", "SAMPLES", int_text(t.warmup),
            "Samples at the start of each window excluded from the loss", Kind::Int),
        def("batch-windows", "INT", int_text(t.batch_windows), "Windows per Adam step (0: all)",
            Kind::Int),
        def("anchor-stride", "SAMPLES", int_text(t.anchor_stride),
            "With --horizon: anchor a horizon window at every N-th sample of a training window "
            "(0: only eval's consecutive windows)",
            Kind::Int),
        def("val-fraction", "FRACTION", format_double(t.val_fraction),
            "Tail of the training data held out for early stopping", Kind::Number),
        def("val-blocks", "N", int_text(t.val_blocks),
            "The validation samples (--val-fraction) as N blocks spread over the data, the last "
            "at its end (1: the tail alone)",
            Kind::Int),
        def("cv-folds", "K|auto", "auto",
            "Batch trainer: choose the number of epochs by K-fold cross-validation on the "
            "training data (K trainings, each validated on one of K blocks), then train on all "
            "of it for that many (0: off, the validation tail judges); auto: " +
                int_text(kAutoCvFolds) +
                " folds when an epoch is one Adam step (the training windows fit in one batch) "
                "from the linear start, else off (docs/engine.md)",
            Kind::IntOrAuto),
        def("patience", "EPOCHS|auto", int_text(t.patience),
            "Epochs without improvement before stopping (0: off); auto: " + int_text(t.patience) +
                " epochs but at least " + int_text(kAutoPatienceSteps) + " optimizer steps",
            Kind::IntOrAuto),
        def("max-steps", "N", int_text(t.max_steps),
            "At most N optimizer steps, whatever --epochs says (0: no cap; the deep recipe: " +
                int_text(kDeepRecipeMaxSteps) + ")",
            Kind::Int),
        def("clip", "NORM", format_double(t.clip_norm), "Gradient norm clip (0: off)",
            Kind::Number),
        def("weight-decay", "NUMBER", format_double(t.weight_decay),
            "Adam: after each step the layers' input weights shrink by the factor 1 - lr * "
            "NUMBER (decoupled weight decay; not the linear bypass; 0: off; docs/engine.md)",
            Kind::Number),
        def("recipe", "KIND", "auto",
            "linear: the options' own defaults (the linear start); poles: the linear start "
            "with the layers' poles seeded from the linear model (--layer-poles linear); deep: "
            "a deeper network from a random start with many small steps (" +
                deep_recipe_text() +
                "); layers: the layers alone from their random draw (--linear-outputs none); "
                "options given beside a recipe win; auto: when no option of the architecture "
                "or the training procedure is given and the horizon is inf, the one of the three "
                "with the lowest cross-validated error on the training data (leaving one "
                "mission or segment out, else " +
                int_text(kRecipeFolds) +
                " blocks; a tie keeps linear), else linear (docs/engine.md, Recipes and "
                "Choices)",
            Kind::Choice, {"auto", "linear", "poles", "deep", "layers"}),
        def("seed", "INT", "1", "Seed of every random choice", Kind::Seed),
    };
  }();
  return defs;
}

const OptionDef* find_def(std::string_view name) {
  for (const auto& d : option_defs()) {
    if (d.info.name == name) return &d;
  }
  return nullptr;
}

std::vector<std::string> split_names(std::string_view text) { return split_option_list(text); }

std::string join_names(const std::vector<std::string>& items) { return join_option_list(items); }

// The canonical text of one option's value; Error naming the option otherwise.
std::string canonical(const OptionDef& d, const std::string& value) {
  const std::string what = "--" + d.info.name;
  auto bad = [&](const std::string& expected) {
    return Error(what + ": expected " + expected + ", got '" + value + "'");
  };
  switch (d.kind) {
    case Kind::IntOrAuto:
      if (value == "auto") return value;
      [[fallthrough]];
    case Kind::Int: {
      auto v = parse_int(value);
      if (!v || *v < std::numeric_limits<int>::min() || *v > std::numeric_limits<int>::max())
        throw bad("an integer");
      return std::to_string(*v);
    }
    case Kind::Seed: {
      auto v = parse_int(value);
      if (!v || *v < 0) throw bad("an integer >= 0");
      return std::to_string(*v);
    }
    case Kind::Number:
    case Kind::Seconds: {
      auto v = parse_double(value);
      if (!v || !std::isfinite(*v)) throw bad("a finite number");
      return format_double(*v);
    }
    case Kind::Horizon: {
      const double h = parse_horizon(value);
      return std::isinf(h) ? "inf" : format_double(h);
    }
    case Kind::Choice:
      if (std::find(d.info.choices.begin(), d.info.choices.end(), value) == d.info.choices.end())
        throw bad("one of " + join_names(d.info.choices));
      return value;
    case Kind::Names: {
      auto names = split_names(value);
      if (names.empty()) throw bad("a comma-separated list of channel names");
      return join_names(names);
    }
    case Kind::Sizes: {
      std::vector<std::string> sizes;
      for (const auto& item : split_names(value)) {
        auto n = parse_int(item);
        if (!n || *n < 1 || *n > 100000) throw bad("sizes like 16 or 16,8");
        sizes.push_back(std::to_string(*n));
      }
      // An empty list would mean no hidden layer, which --hidden 0 refuses: --layers says it.
      if (sizes.empty())
        throw bad("sizes like 16 or 16,8 (a network without hidden layers: --layers)");
      return join_names(sizes);
    }
    case Kind::Layers: {
      std::string text;
      for (char c : value) {
        if (c != ' ') text.push_back(c);
      }
      return text;
    }
    case Kind::Clock: {
      std::vector<std::string> items;
      for (const auto& item : split_names(value)) {
        // The last '=': a stream name may hold one, a clock name never does.
        auto eq = item.rfind('=');
        if (eq == std::string::npos || eq == 0) throw bad("STREAM=receive|source");
        logger::parse_clock(item.substr(eq + 1));  // validates
        items.push_back(item);
      }
      std::sort(items.begin(), items.end());
      return join_names(items);
    }
    case Kind::Flag:
      if (value == "true" || value == "1") return "true";
      if (value == "false" || value == "0") return "false";
      throw bad("true or false");
  }
  return value;
}

}  // namespace

std::string join_option_list(const std::vector<std::string>& items) {
  std::string text;
  for (const std::string& item : items) {
    if (!text.empty()) text += ',';
    const bool quote = item.find_first_of(",\"") != std::string::npos ||
                       (!item.empty() && (item.front() == ' ' || item.back() == ' '));
    if (!quote) {
      text += item;
      continue;
    }
    text += '"';
    for (char c : item) {
      if (c == '"') text += '"';
      text += c;
    }
    text += '"';
  }
  return text;
}

std::vector<std::string> split_option_list(std::string_view text) {
  std::vector<std::string> out;
  std::size_t i = 0;
  auto skip_spaces = [&] {
    while (i < text.size() && text[i] == ' ') ++i;
  };
  while (i <= text.size()) {
    skip_spaces();
    std::string item;
    if (i < text.size() && text[i] == '"') {
      const std::size_t open = i++;
      for (;; ++i) {
        if (i >= text.size()) {
          throw Error("unterminated quote at character " + std::to_string(open + 1) + " of '" +
                      std::string(text) + "'");
        }
        if (text[i] == '"') {
          if (i + 1 < text.size() && text[i + 1] == '"') {
            item += '"';
            ++i;
          } else {
            ++i;
            break;
          }
        } else {
          item += text[i];
        }
      }
      skip_spaces();
      if (i < text.size() && text[i] != ',') {
        throw Error("text after a closing quote at character " + std::to_string(i + 1) + " of '" +
                    std::string(text) + "' (a list item is \"...\" or plain)");
      }
      out.push_back(std::move(item));
    } else {
      const std::size_t end = std::min(text.find(',', i), text.size());
      std::string_view plain = text.substr(i, end - i);
      while (!plain.empty() && plain.back() == ' ') plain.remove_suffix(1);
      if (!plain.empty()) out.emplace_back(plain);
      i = end;
    }
    ++i;  // past the ','
  }
  return out;
}

const std::vector<TrainOptionInfo>& train_option_table() {
  static const std::vector<TrainOptionInfo> table = [] {
    std::vector<TrainOptionInfo> t;
    for (const auto& d : option_defs()) t.push_back(d.info);
    return t;
  }();
  return table;
}

TrainOptionValues deep_recipe(std::size_t outputs) {
  TrainOptionValues out;
  for (const auto& [name, value] : deep_recipe_items()) {
    std::string v = value;
    for (std::size_t at = v.find('N'); at != std::string::npos; at = v.find('N', at)) {
      v.replace(at, 1, std::to_string(outputs));
    }
    out[name] = v;
  }
  return out;
}

bool recipe_is_auto(const TrainOptionValues& given) {
  const auto recipe = given.find("recipe");
  if (recipe != given.end() && recipe->second != "auto") return false;
  for (const char* name : kRecipeKeys) {
    if (given.contains(name)) return false;
  }
  // A finite horizon: the linear recipe (the deep one lost on every such fold, docs/engine.md).
  const auto horizon = given.find("horizon");
  return horizon == given.end() || !std::isfinite(parse_horizon(horizon->second));
}

namespace {

// `given` with the recipe's options where none is given (--recipe poles, layers, deep).
TrainOptionValues with_recipe(const TrainOptionValues& given) {
  // The recipes of one option each: the linear start with that option.
  static const std::map<std::string, std::pair<std::string, std::string>> kOneOption = {
      {"poles", {"layer-poles", "linear"}}, {"layers", {"linear-outputs", "none"}}};
  const auto recipe = given.find("recipe");
  if (recipe == given.end()) return given;
  if (const auto one = kOneOption.find(recipe->second); one != kOneOption.end()) {
    TrainOptionValues out = given;
    out.try_emplace(one->second.first, one->second.second);
    return out;
  }
  if (recipe->second != "deep") return given;
  for (const char* replaced : kReplacedByLayers) {
    if (given.contains(replaced) && !given.contains("layers")) {
      throw Error(std::string("--recipe deep sets --layers, which cannot be combined with --") +
                  replaced + " (give --layers instead)");
    }
  }
  const auto outputs = given.find("outputs");
  const OptionDef* outputs_def = find_def("outputs");
  const std::size_t n = split_names(outputs != given.end()   ? outputs->second
                                    : outputs_def != nullptr ? outputs_def->info.default_value
                                                             : std::string())
                            .size();
  TrainOptionValues out = given;
  for (const auto& [name, value] : deep_recipe(n)) out.try_emplace(name, value);
  return out;
}

}  // namespace

TrainOptionValues resolve_train_options(const TrainOptionValues& options) {
  const TrainOptionValues given = with_recipe(options);
  TrainOptionValues out;
  for (const auto& [name, value] : given) {
    const OptionDef* d = find_def(name);
    if (!d) throw Error("unknown train option '" + name + "'");
    try {
      out[name] = canonical(*d, value);
    } catch (const Error& e) {
      const std::string what = e.what();
      // canonical() names the option itself; a list that does not split does not.
      // NOLINTNEXTLINE(performance-inefficient-string-concatenation): error message, built once
      throw Error(what.rfind("--", 0) == 0 ? what : "--" + name + ": " + what);
    }
  }
  if (given.contains("layers")) {
    for (const char* replaced : kReplacedByLayers) {
      if (given.contains(replaced)) {
        throw Error(std::string("--layers gives every layer explicitly and cannot be combined "
                                "with --") +
                    replaced);
      }
    }
  }
  for (const auto& d : option_defs()) {
    if (!out.contains(d.info.name)) out[d.info.name] = d.info.default_value;
  }
  if (out["init"].empty()) out["init"] = out["trainer"] == "online" ? "random" : "linear";
  if (out["initial-state"].empty())
    out["initial-state"] = out["init"] == "linear" ? "observer" : "zero";
  if (out["max-gap"].empty()) {
    const double rate = *parse_double(out["rate"]);
    // 1 s as for `sync`, but never less than 3 grid periods, so that slowly sampled data (the
    // Cascaded Tanks at Ts = 4 s) is not cut at every sample.
    out["max-gap"] = format_double(rate > 0 ? std::max(1.0, 3.0 / rate) : 1.0);
  }
  return out;
}

TrainJob make_train_job(const TrainOptionValues& given) {
  const TrainOptionValues v = resolve_train_options(given);
  auto num = [&](const char* name) { return *parse_double(v.at(name)); };
  auto integer = [&](const char* name) { return static_cast<int>(*parse_int(v.at(name))); };
  TrainJob job;
  job.dataset.rate_hz = num("rate");
  if (job.dataset.rate_hz < 0) throw Error("--rate must be > 0 Hz");
  job.dataset.inputs = split_names(v.at("inputs"));
  job.dataset.outputs = split_names(v.at("outputs"));
  // A channel twice is a typo, and an output among the inputs makes the model copy it (a
  // simulation that is fed the answer).
  for (const auto* list : {&job.dataset.inputs, &job.dataset.outputs}) {
    for (std::size_t i = 0; i < list->size(); ++i) {
      if (std::find(list->begin(), list->begin() + static_cast<std::ptrdiff_t>(i), (*list)[i]) !=
          list->begin() + static_cast<std::ptrdiff_t>(i)) {
        throw Error(std::string(list == &job.dataset.inputs ? "--inputs" : "--outputs") +
                    " names '" + (*list)[i] + "' twice");
      }
    }
  }
  for (const auto& name : job.dataset.outputs) {
    if (std::find(job.dataset.inputs.begin(), job.dataset.inputs.end(), name) !=
        job.dataset.inputs.end()) {
      throw Error("'" + name +
                  "' is both an input and an output: a model fed its own output would only copy "
                  "it (drop it from --inputs)");
    }
  }
  for (const auto& item : split_names(v.at("clock"))) {
    const auto eq = item.rfind('=');
    job.dataset.clocks[item.substr(0, eq)] = item.substr(eq + 1);
  }
  job.dataset.max_gap_s = num("max-gap");
  if (!(job.dataset.max_gap_s > 0)) throw Error("--max-gap must be > 0 seconds");
  job.dataset.derive = derived_channels(job.dataset.inputs, job.dataset.outputs);

  if (given.contains("layers") || !v.at("layers").empty()) job.layers = v.at("layers");
  auto& arch = job.architecture;
  arch.inputs = static_cast<int>(job.dataset.inputs.size());
  arch.outputs = static_cast<int>(job.dataset.outputs.size());
  arch.input_layer = parse_input_layer(v.at("input-layer"));
  arch.hidden.clear();
  for (const auto& h : split_names(v.at("hidden"))) arch.hidden.push_back(*parse_int(h));
  arch.P = integer("P");
  arch.Q = integer("Q");
  if (arch.P < 0 || arch.Q < 0 || arch.P > kMaxFilterOrder || arch.Q > kMaxFilterOrder) {
    throw Error("--P and --Q must be from 0 to " + std::to_string(kMaxFilterOrder) + " (got " +
                std::to_string(arch.P) + " and " + std::to_string(arch.Q) + ")");
  }
  arch.output_activation = parse_activation(v.at("output-activation"));
  arch.bias = v.at("no-bias") != "true";

  job.horizon_s = parse_horizon(v.at("horizon"));
  job.trainer = parse_trainer_kind(v.at("trainer"));
  job.online.eta = num("online-lr");
  job.online.variant = parse_online_variant(v.at("online-variant"));
  job.online.validate();
  auto& o = job.options;
  o.optimizer = parse_optimizer(v.at("optimizer"));
  o.lr = num("lr");
  // auto: the library's epochs and patience, extended to step budgets (TrainOptions).
  if (v.at("epochs") == "auto") {
    o.min_steps = kAutoMinSteps;
  } else {
    o.epochs = integer("epochs");
  }
  if (v.at("patience") == "auto") {
    o.patience_steps = kAutoPatienceSteps;
  } else {
    o.patience = integer("patience");
  }
  o.restarts = integer("restarts");
  o.window = integer("window");
  o.warmup = integer("train-warmup");
  o.batch_windows = integer("batch-windows");
  o.anchor_stride = integer("anchor-stride");
  o.val_fraction = num("val-fraction");
  o.val_blocks = integer("val-blocks");
  o.cv_folds = v.at("cv-folds") == "auto" ? TrainOptions::kCvAuto : integer("cv-folds");
  o.max_steps = integer("max-steps");
  o.clip_norm = num("clip");
  o.weight_decay = num("weight-decay");
  o.seed = static_cast<std::uint64_t>(*parse_int(v.at("seed")));
  o.init_kind = parse_init_kind(v.at("init"));
  o.linear_epochs = integer("linear-epochs");
  o.linear_poles = v.at("layer-poles") == "linear";
  o.initial_state = parse_initial_state(v.at("initial-state"));
  if (o.initial_state == InitialState::Observer && o.init_kind != InitKind::Linear) {
    throw Error(
        "--initial-state observer needs --init linear (the observer runs the linear "
        "bypass)");
  }
  // auto: the linear start until choose_recipe() has chosen (start_is_auto()).
  const std::string linear_outputs = v.at("linear-outputs");
  if (linear_outputs != "all" && linear_outputs != "auto") {
    if (o.init_kind != InitKind::Linear)
      throw Error("--linear-outputs needs --init linear (it chooses which outputs start linear)");
    const auto names =
        linear_outputs == "none" ? std::vector<std::string>{} : split_names(linear_outputs);
    for (const auto& name : names) {
      if (std::find(job.dataset.outputs.begin(), job.dataset.outputs.end(), name) ==
          job.dataset.outputs.end()) {
        throw Error("--linear-outputs: '" + name + "' is not one of --outputs (" + v.at("outputs") +
                    "), nor all or none");
      }
    }
    for (std::size_t i = 0; i < job.dataset.outputs.size(); ++i) {
      if (std::find(names.begin(), names.end(), job.dataset.outputs[i]) == names.end())
        o.random_outputs.push_back(static_cast<int>(i));
    }
  }
  if (o.linear_poles && o.init_kind != InitKind::Linear) {
    throw Error("--layer-poles linear needs --init linear (the poles come from the linear start)");
  }
  if (o.init_kind == InitKind::Linear && job.trainer == TrainerKind::Online) {
    throw Error(
        "--init linear needs the batch trainer (the online trainer starts with "
        "--init random)");
  }
  o.validate();
  const TrainOptionValues chosen = with_recipe(given);
  job.grow_budget = job.trainer == TrainerKind::Batch && o.optimizer == OptimizerKind::Adam &&
                    !chosen.contains("epochs") && !chosen.contains("patience") &&
                    !chosen.contains("max-steps");
  return job;
}

// ---- Training --------------------------------------------------------------------------------

std::vector<Sequence> normalized_sequences(const SequenceSet& set, const Normalization& norm) {
  std::vector<Sequence> out;
  for (std::size_t s = 0; s < set.segments(); ++s) {
    out.push_back({norm.normalize_inputs(set.inputs[s]), norm.normalize_outputs(set.outputs[s])});
  }
  return out;
}

namespace {

nlohmann::json exclusions_json(const std::vector<TimeRange>& exclude) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& r : exclude) list.push_back(to_string(r));
  return list;
}

}  // namespace

NetworkSpec network_spec(const TrainJob& job) {
  NetworkSpec spec = job.layers
                         ? parse_layers(*job.layers, static_cast<int>(job.dataset.inputs.size()),
                                        job.dataset.outputs)
                         : make_network_spec(job.architecture);
  if (job.options.init_kind == InitKind::Linear) {
    if (!spec.bypass.empty()) {
      throw Error(
          "--layers with a '+' bypass needs --init random (--init linear adds its own "
          "linear bypass)");
    }
    spec.bypass = linear_bypass(spec.inputs, spec.outputs());
  }
  return spec;
}

ModelFile new_model(const TrainJob& job, const SequenceSet& data,
                    const std::vector<std::string>& missions,
                    const std::vector<std::string>& dataset_hashes,
                    const std::string* baselines_json) {
  if (data.segments() == 0) throw Error("no training data left (every sample is excluded)");
  ModelFile model;
  model.dataset = job.dataset;
  if (model.dataset.rate_hz <= 0) model.dataset.rate_hz = data.rate_hz;
  model.trainer = job.trainer;
  model.online = job.online;
  model.options = job.options;
  if (std::isfinite(job.horizon_s)) {
    ProtocolOptions protocol;
    protocol.rate_hz = model.dataset.rate_hz;
    protocol.horizon_s = job.horizon_s;
    try {
      protocol.validate();
    } catch (const Error& e) {
      throw Error(std::string("--horizon: ") + e.what());
    }
    model.options.horizon = protocol.horizon_samples();
  } else {
    model.options.horizon = 0;
  }
  model.options.validate();
  model.spec = network_spec(job);
  model.normalization =
      Normalization::fit(data.inputs, data.outputs, data.input_channels, data.output_channels);
  if (job.grow_budget) {
    // Long data: the budget in optimizer steps (kLongDataStepsPerEpoch).
    const auto windows = static_cast<Index>(
        split_data(normalized_sequences(data, model.normalization), model.options).windows.size());
    const Index batch = model.options.batch_windows == 0
                            ? windows
                            : std::min<Index>(model.options.batch_windows, windows);
    const Index steps = batch > 0 ? (windows + batch - 1) / batch : 0;
    if (steps >= kLongDataStepsPerEpoch) {
      model.options.min_steps = std::max(model.options.min_steps, kLongDataMinSteps);
      model.options.patience_steps = std::max(model.options.patience_steps, kLongDataPatienceSteps);
      model.info["budget"] = {{"steps_per_epoch", steps},
                              {"min_steps", model.options.min_steps},
                              {"patience_steps", model.options.patience_steps}};
    }
  }
  // Baselines are fitted now, on the same training data in physical units, and travel with the
  // model so that every evaluation can show them.
  model.info["baselines"] = baselines_json
                                ? *baselines_json
                                : baselines_to_json(fit_baselines(data.inputs, data.outputs));
  model.info["missions"] = missions;
  model.info["datasets"] = dataset_hashes;
  model.info["exclude"] = exclusions_json(job.exclude);
  model.info["horizon_s"] =
      model.options.horizon > 0
          ? nlohmann::json(static_cast<double>(model.options.horizon) / model.dataset.rate_hz)
          : nlohmann::json("inf");
  return model;
}

void record_given_options(ModelFile& model, const TrainOptionValues& given) {
  model.info["given_options"] = given;
}

namespace {

// --epochs may change on a resume (a run may be extended); every other given option must not.
void check_same_options(const ModelFile& checkpoint, TrainOptionValues given) {
  const auto recorded = checkpoint.info.find("given_options");
  if (recorded == checkpoint.info.end() || !recorded->is_object()) return;
  TrainOptionValues before;
  for (const auto& [key, value] : recorded->items()) {
    if (value.is_string()) before[key] = value.get<std::string>();
  }
  // Compared resolved, so that a default given explicitly (--seed 1) is the same run: both then
  // hold every option of the table.
  before = resolve_train_options(before);
  given = resolve_train_options(given);
  for (const auto& [key, value] : before) {
    const std::string& now = given.at(key);
    if (key == "epochs" || value == now) continue;
    const std::string option = "--" + key;  // a structured binding: clang captures none
    auto text = [&](const std::string& v) { return option + " " + (v.empty() ? "''" : v); };
    throw Error("the checkpoint was started with " + text(value) + ", this command gives " +
                text(now) +
                ": resume with the options it was started with (only --epochs may change), or "
                "train afresh without --resume");
  }
}

}  // namespace

ModelFile resume_model(ModelFile checkpoint, const std::vector<std::string>& dataset_hashes,
                       const std::vector<TimeRange>& exclude, const TrainOptionValues& given,
                       int epochs, int threads) {
  if (checkpoint.trainer != TrainerKind::Batch) {
    throw Error("--resume applies to the batch trainer only");
  }
  const auto trained_on = checkpoint.info.value("datasets", std::vector<std::string>{});
  if (trained_on != dataset_hashes) {
    auto text = [](const std::vector<std::string>& hashes) {
      std::string t;
      for (const auto& h : hashes) t += (t.empty() ? "" : ", ") + h.substr(0, 12);
      return t.empty() ? std::string("none") : t;
    };
    throw Error("the checkpoint was trained on dataset(s) " + text(trained_on) + ", this data is " +
                text(dataset_hashes) +
                ": resume with the same missions and dataset, or train afresh without --resume");
  }
  if (checkpoint.info.value("exclude", nlohmann::json::array()) != exclusions_json(exclude)) {
    throw Error("the checkpoint was trained with --exclude " +
                checkpoint.info.value("exclude", nlohmann::json::array()).dump() +
                ", this run has " + exclusions_json(exclude).dump() +
                ": resume with the same exclusions");
  }
  check_same_options(checkpoint, given);
  checkpoint.options.epochs = epochs;  // a resumed run may be extended
  checkpoint.options.threads = threads;
  checkpoint.options.validate();
  return checkpoint;
}

void warm_start(ModelFile& model, const ModelFile& from) {
  if (layers_text(model.spec) != layers_text(from.spec) ||
      DynamicNetwork(model.spec).parameter_count() != from.network().parameter_count()) {
    throw Error("cannot warm-start layers " + layers_text(model.spec) +
                " from a model with layers " + layers_text(from.spec));
  }
  if (model.normalization.input_channels != from.normalization.input_channels ||
      model.normalization.output_channels != from.normalization.output_channels) {
    throw Error("cannot warm-start: the model to start from has other input or output channels");
  }
  model.parameters = from.parameters;
  model.normalization = from.normalization;
  model.options.initialize = false;
  model.options.init_kind = InitKind::Random;  // no linear start over the given parameters
  model.state = TrainerState{};
}

TrainOptionValues warm_start_options(const TrainOptionValues& given, const ModelFile& from) {
  // The options that decide the network's shape: given any of them, the user chose it.
  static constexpr const char* kArchitecture[] = {
      "recipe",  "P",   "Q", "hidden", "layers", "input-layer", "output-activation",
      "no-bias", "init"};
  for (const char* name : kArchitecture) {
    if (given.contains(name)) return given;
  }
  TrainOptionValues options = given;
  const auto recorded = from.info.find("given_options");
  if (recorded != from.info.end() && recorded->is_object()) {
    std::vector<std::string> procedure(std::begin(kRecipeKeys), std::end(kRecipeKeys));
    procedure.emplace_back("recipe");
    for (const std::string& name : procedure) {
      const auto value = recorded->find(name);
      // What the command gives wins.
      if (value != recorded->end() && value->is_string()) options.try_emplace(name, *value);
    }
  }
  const auto chosen = from.info.find("recipe");
  if (chosen != from.info.end() && chosen->is_object() && chosen->value("selected", false)) {
    // A start choice picked the outputs that keep the linear start; a recipe choice the recipe.
    if (chosen->value("choice", std::string("recipe")) == "start") {
      if (!given.contains("linear-outputs"))
        options["linear-outputs"] = chosen->value("linear_outputs", std::string("all"));
    } else {
      options["recipe"] = chosen->value("chosen", std::string("linear"));
    }
  }
  return options;
}

nlohmann::json summary_to_json(const TrainSummary& s) {
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  nlohmann::json curve_train = nlohmann::json::array(), curve_val = nlohmann::json::array();
  for (double v : s.curve.train) curve_train.push_back(num(v));
  for (double v : s.curve.val) curve_val.push_back(num(v));
  nlohmann::json starts = nlohmann::json::array();
  for (double v : s.start_losses) starts.push_back(num(v));
  nlohmann::json out = {{"status", to_string(s.status)},
                        {"message", s.message},
                        {"epochs_run", s.epochs_run},
                        {"best_epoch", s.best_epoch},
                        {"best_start", s.best_start},
                        {"start_losses", starts},
                        {"final_train_loss", num(s.final_train_loss)},
                        {"final_val_loss", num(s.final_val_loss)},
                        {"best_loss", num(s.best_loss)},
                        {"seconds", s.seconds},
                        {"train_samples", s.train_samples},
                        {"val_samples", s.val_samples},
                        {"windows", s.windows},
                        {"learning_curve", {{"train", curve_train}, {"val", curve_val}}}};
  if (s.cv_epochs >= 0) {
    nlohmann::json folds = nlohmann::json::array();
    for (const auto& c : s.cv_curves) {
      nlohmann::json f = nlohmann::json::array();
      for (double v : c) f.push_back(num(v));
      folds.push_back(f);
    }
    out["cv"] = {{"epochs", s.cv_epochs}, {"fold_val_curves", folds}};
  }
  return out;
}

TrainSummary fit_model(ModelFile& model, const SequenceSet& data, const TrainCallbacks& callbacks) {
  DynamicNetwork network(model.spec);
  const auto sequences = normalized_sequences(data, model.normalization);
  TrainSummary summary;
  if (model.trainer == TrainerKind::Online) {
    // The paper's per-sample algorithm, `epochs` passes over the training segments, starting
    // from the seeded initialization.
    Random random(model.options.seed);
    if (model.options.initialize) {
      network.initialize(random, model.options.init);
    } else {
      network.set_parameters(model.parameters);  // warm start
    }
    const auto start = std::chrono::steady_clock::now();
    OnlineTrainer trainer(network, model.online);
    for (int epoch = 1; epoch <= model.options.epochs; ++epoch) {
      const auto pass_start = std::chrono::steady_clock::now();
      for (const auto& seq : sequences) {
        trainer.reset();
        trainer.run(seq.inputs, seq.outputs);
      }
      const double loss = sequence_loss(network, sequences, model.options.loss());
      summary.curve.train.push_back(loss);
      summary.curve.val.push_back(std::numeric_limits<double>::quiet_NaN());
      summary.epochs_run = epoch;
      if (callbacks.log) {
        callbacks.log("online pass " + std::to_string(epoch) + "/" +
                      std::to_string(model.options.epochs) + "  free-run loss " +
                      format_fixed(loss, 6));
      }
      if (callbacks.on_epoch) {
        EpochReport r;
        r.epoch = epoch;
        r.epochs = model.options.epochs;
        r.train_loss = loss;
        r.seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - pass_start).count();
        if (!callbacks.on_epoch(r, TrainerState{})) {
          summary.status = TrainStatus::Interrupted;
          break;
        }
      }
    }
    summary.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    summary.best_epoch = summary.epochs_run;
    summary.final_train_loss =
        summary.curve.train.empty() ? summary.final_train_loss : summary.curve.train.back();
    summary.best_loss = summary.final_train_loss;
    summary.message = "online training (" + std::string(to_string(model.online.variant)) + "), " +
                      std::to_string(summary.epochs_run) + " passes";
    model.parameters = network.parameters();
    model.info["online"] = {{"eta", model.online.eta},
                            {"variant", to_string(model.online.variant)},
                            {"passes", summary.epochs_run},
                            {"updates", trainer.steps()},
                            {"skipped_updates", trainer.skipped_updates()},
                            {"seconds", summary.seconds}};
  } else {
    // A resumed state, or a warm start (warm_start()), continues from the model's parameters.
    if (model.state.started() || !model.options.initialize)
      network.set_parameters(model.parameters);
    summary = train_batch(network, sequences, model.options, model.state, callbacks.on_epoch);
    model.parameters = network.parameters();  // the best epoch's parameters
  }
  model.info["summary"] = summary_to_json(summary);
  return summary;
}

// ---- Recipes and the start: choices by cross-validation ---------------------------------------

namespace {

// Block `fold` of `folds` consecutive blocks of the samples (counted over the segments in order):
// the rest as `train` (exclude_time() of the block's stretch of each segment), the block as a
// mask over `data`'s samples in `held`.
void split_fold(const SequenceSet& data, int folds, int fold, SequenceSet& train,
                std::vector<SampleMask>& held) {
  const Index total = data.samples();
  const Index lo = total * fold / folds;
  const Index hi = total * (fold + 1) / folds;
  std::vector<TimeRange> block;
  held.clear();
  Index offset = 0;
  for (std::size_t s = 0; s < data.segments(); ++s) {
    const Index n = data.inputs[s].rows();
    const Index a = std::clamp<Index>(lo - offset, 0, n);
    const Index b = std::clamp<Index>(hi - offset, 0, n);
    if (b > a) {
      block.push_back({data.mission[s], logger::grid_time_s(data.start_s[s], data.rate_hz, a),
                       logger::grid_time_s(data.start_s[s], data.rate_hz, b)});
    }
    SampleMask mask = SampleMask::Constant(n, false);
    mask.segment(a, b - a).setConstant(true);
    held.push_back(std::move(mask));
    offset += n;
  }
  train = exclude_time(data, block);
}

// The segments of `data` whose index `keep` accepts, as a set of their own.
SequenceSet segments_where(const SequenceSet& data, const std::function<bool(std::size_t)>& keep) {
  SequenceSet out;
  out.rate_hz = data.rate_hz;
  out.input_channels = data.input_channels;
  out.output_channels = data.output_channels;
  for (std::size_t s = 0; s < data.segments(); ++s) {
    if (!keep(s)) continue;
    out.inputs.push_back(data.inputs[s]);
    out.outputs.push_back(data.outputs[s]);
    out.start_s.push_back(data.start_s[s]);
    out.mission.push_back(data.mission[s]);
  }
  return out;
}

// The held-out error of choose_recipe(), per output channel: the model runs over `test` as
// `eval` runs it (free run from its initial state, eval's default warm-up, anchored windows of
// `horizon_s`) and is scored on the `held` samples only: (RMSE / sd)^2.
std::vector<double> heldout_errors(const ModelFile& model, const SequenceSet& test,
                                   const std::vector<SampleMask>& held, double horizon_s,
                                   const Vector& sd) {
  ProtocolOptions protocol;
  protocol.rate_hz = test.rate_hz;
  protocol.horizon_s = horizon_s;
  protocol.warmup_s = default_warmup_s(test.rate_hz);
  ProtocolOutput out =
      apply_protocol(test.outputs, simulate_model(model, test, std::nullopt), protocol, true);
  for (std::size_t s = 0; s < out.evaluated.size(); ++s) {
    out.evaluated[s] = out.evaluated[s] && held[s];
  }
  std::vector<bool> is_angle;
  for (const auto& c : test.output_channels) is_angle.push_back(c.is_angle);
  const auto metrics = pooled_metrics(test.outputs, out.reported, out.evaluated, is_angle);
  std::vector<double> errors;
  for (std::size_t c = 0; c < metrics.size(); ++c) {
    const double r = metrics[c].rmse / sd(static_cast<Index>(c));
    errors.push_back(std::isfinite(r) ? r * r : std::numeric_limits<double>::infinity());
  }
  return errors;
}

double mean_of(const std::vector<double>& v) {
  if (v.empty()) return std::numeric_limits<double>::infinity();
  double sum = 0.0;
  for (double x : v) sum += x / static_cast<double>(v.size());
  return sum;
}

}  // namespace

ChoiceFolds choice_folds(const SequenceSet& data) {
  ChoiceFolds folds;
  // The groups: missions in order of first appearance, else segments.
  std::vector<std::string> missions;
  for (const auto& m : data.mission) {
    if (std::find(missions.begin(), missions.end(), m) == missions.end()) missions.push_back(m);
  }
  std::vector<int> group(data.segments());
  std::vector<std::string> group_names;
  if (missions.size() >= 2) {
    folds.kind = "mission";
    group_names = missions;
    for (std::size_t s = 0; s < data.segments(); ++s) {
      group[s] = static_cast<int>(std::find(missions.begin(), missions.end(), data.mission[s]) -
                                  missions.begin());
    }
  } else if (data.segments() >= 2) {
    folds.kind = "segment";
    for (std::size_t s = 0; s < data.segments(); ++s) {
      group[s] = static_cast<int>(s);
      group_names.push_back(data.mission[s] + "#" + std::to_string(s + 1));
    }
  } else {
    folds.kind = "block";
    for (int f = 0; f < kRecipeFolds; ++f) {
      SequenceSet train;
      std::vector<SampleMask> held;
      split_fold(data, kRecipeFolds, f, train, held);
      folds.train.push_back(std::move(train));
      folds.test.push_back(data);
      folds.held.push_back(std::move(held));
      folds.held_out.push_back({"block " + std::to_string(f + 1)});
    }
    return folds;
  }
  const int groups = static_cast<int>(group_names.size());
  const int k = std::min(groups, kMaxGroupFolds);
  for (int f = 0; f < k; ++f) {
    auto in_fold = [&](std::size_t s) { return group[s] * k / groups == f; };
    folds.train.push_back(segments_where(data, [&](std::size_t s) { return !in_fold(s); }));
    folds.test.push_back(segments_where(data, in_fold));
    std::vector<SampleMask> held;
    for (const auto& inputs : folds.test.back().inputs)
      held.push_back(SampleMask::Constant(inputs.rows(), true));
    folds.held.push_back(std::move(held));
    std::vector<std::string> names;
    for (int g = 0; g < groups; ++g) {
      if (g * k / groups == f) names.push_back(group_names[static_cast<std::size_t>(g)]);
    }
    folds.held_out.push_back(std::move(names));
  }
  return folds;
}

bool start_is_auto(const TrainOptionValues& given) {
  const auto outputs = given.find("linear-outputs");
  return outputs != given.end() && outputs->second == "auto";
}

RecipeChoice choose_recipe(const TrainOptionValues& given, const SequenceSet& data,
                           const TrainCallbacks& callbacks, int threads) {
  RecipeChoice choice;
  choice.options = given;
  choice.recipe =
      given.contains("recipe") && given.at("recipe") != "auto" ? given.at("recipe") : "linear";
  const bool recipes = recipe_is_auto(given);
  if ((!recipes && !start_is_auto(given)) || data.segments() == 0) return choice;
  choice.kind = recipes ? "recipe" : "start";
  const std::vector<std::string> candidates =
      recipes ? std::vector<std::string>(std::begin(kRecipes), std::end(kRecipes))
              : std::vector<std::string>{"linear", "layers"};
  const auto start = std::chrono::steady_clock::now();
  const Vector sd =
      Normalization::fit(data.inputs, data.outputs, data.input_channels, data.output_channels)
          .output_std;
  for (const auto& c : data.output_channels) choice.output_names.push_back(c.name);
  // The baselines are not part of the score: every fold model shares one fit of them.
  const std::string baselines = baselines_to_json(BaselineModels{});
  const ChoiceFolds folds = choice_folds(data);
  choice.fold_kind = folds.kind;
  if (callbacks.log) {
    const std::string how = std::to_string(folds.folds()) + "-fold cross-validation (" +
                            (folds.kind == "block" ? std::string("consecutive blocks")
                                                   : "leave one " + folds.kind + " out") +
                            ") on the training data";
    callbacks.log(recipes ? "choosing the recipe (linear, poles or deep) by " + how +
                                " (--recipe linear|poles|deep skips this)"
                          : "choosing each output's start (the linear start or the layers "
                            "alone) by " +
                                how + " (--linear-outputs auto; all, none or CHANNELS chooses)");
  }
  for (const std::string& recipe : candidates) {
    TrainOptionValues options = given;
    options["recipe"] = recipe;
    if (!recipes) {
      options.erase("linear-outputs");  // auto: each candidate's own start
      // The start's candidates stop on their fold's validation tail, not on folds of their own
      // (--cv-folds auto would train each candidate four times on short folds): both candidates
      // are judged alike, at a quarter of the cost.
      options.try_emplace("cv-folds", "0");
    }
    TrainJob job = make_train_job(options);
    job.options.threads = threads;
    // The folds keep the epochs' budget on long data (kLongDataStepsPerEpoch): the candidates are
    // compared at a bounded cost, and the final run alone grows its budget.
    job.grow_budget = false;
    RecipeChoice::Score score{recipe, {}, 0.0, {}};
    std::vector<std::vector<double>> per_output(data.output_channels.size());
    for (int f = 0; f < folds.folds(); ++f) {
      std::string failed;
      std::vector<double> errors;
      if (folds.train[f].segments() == 0) {
        failed = "no training data";
      } else {
        try {
          ModelFile model = new_model(job, folds.train[f], {}, {}, &baselines);
          TrainCallbacks fold_callbacks;
          fold_callbacks.on_epoch = callbacks.on_epoch;
          const TrainSummary s = fit_model(model, folds.train[f], fold_callbacks);
          if (s.status == TrainStatus::Interrupted) {
            choice.interrupted = true;
            return choice;
          }
          if (s.status == TrainStatus::NoData) {
            failed = s.message;
          } else {
            errors = heldout_errors(model, folds.test[f], folds.held[f], job.horizon_s, sd);
          }
        } catch (const Error& e) {
          failed = e.what();
        }
      }
      // A candidate that cannot train on a fold leaves nothing to compare: linear, as without.
      if (!failed.empty()) {
        choice.undecided = true;
        errors.assign(per_output.size(), std::numeric_limits<double>::infinity());
      }
      for (std::size_t c = 0; c < per_output.size(); ++c) per_output[c].push_back(errors[c]);
      score.folds.push_back(mean_of(errors));
      if (callbacks.log) {
        callbacks.log(choice.kind + " " + recipe + ", fold " + std::to_string(f + 1) + "/" +
                      std::to_string(folds.folds()) + ": " +
                      (failed.empty() ? "held-out error " + format_fixed(mean_of(errors), 6)
                                      : "not trained (" + failed + ")") +
                      " (" + (folds.kind == "block" ? "" : folds.kind + " ") +
                      fmt::format("{}", fmt::join(folds.held_out[f], ", ")) + " held out)");
      }
    }
    score.mean = mean_of(score.folds);
    for (const auto& errors : per_output) score.outputs.push_back(mean_of(errors));
    choice.scores.push_back(std::move(score));
  }
  if (recipes) {
    // The lowest mean; a tie keeps the earlier recipe of kRecipes (linear first).
    double best = choice.scores[0].mean;
    choice.recipe = "linear";
    for (std::size_t r = 1; r < choice.scores.size() && !choice.undecided; ++r) {
      if (choice.scores[r].mean < best) {
        best = choice.scores[r].mean;
        choice.recipe = choice.scores[r].recipe;
      }
    }
    choice.options["recipe"] = choice.recipe;
  } else {
    // Per output: the layers alone where their error is lower, the linear start otherwise.
    std::vector<std::string> linear;
    for (std::size_t c = 0; c < choice.output_names.size(); ++c) {
      if (choice.undecided || !(choice.scores[1].outputs[c] < choice.scores[0].outputs[c]))
        linear.push_back(choice.output_names[c]);
    }
    choice.linear_outputs = linear.size() == choice.output_names.size() ? "all"
                            : linear.empty()                            ? "none"
                                                                        : join_names(linear);
    choice.options["linear-outputs"] = choice.linear_outputs;
  }
  choice.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return choice;
}

void apply_recipe(TrainJob& job, const RecipeChoice& choice) {
  if (!choice.selected()) return;
  TrainJob chosen = make_train_job(choice.options);
  chosen.exclude = std::move(job.exclude);
  chosen.options.threads = job.options.threads;
  job = std::move(chosen);
}

nlohmann::json recipe_choice_json(const RecipeChoice& choice) {
  auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  nlohmann::json scores = nlohmann::json::object();
  for (const auto& s : choice.scores) {
    nlohmann::json folds = nlohmann::json::array();
    for (double e : s.folds) folds.push_back(number(e));
    nlohmann::json outputs = nlohmann::json::object();
    for (std::size_t c = 0; c < s.outputs.size() && c < choice.output_names.size(); ++c)
      outputs[choice.output_names[c]] = number(s.outputs[c]);
    scores[s.recipe] = {{"folds", folds}, {"mean", number(s.mean)}, {"outputs", outputs}};
  }
  nlohmann::json j = {{"chosen", choice.recipe},
                      {"choice", choice.kind},
                      {"selected", choice.selected()},
                      {"undecided", choice.undecided},
                      {"folds", choice.selected() ? choice.scores.front().folds.size() : 0},
                      {"fold_kind", choice.fold_kind},
                      {"scores", scores},
                      {"seconds", choice.seconds}};
  if (choice.kind == "start") j["linear_outputs"] = choice.linear_outputs;
  return j;
}

// ---- Evaluation ------------------------------------------------------------------------------

std::vector<Matrix> simulate_model(const ModelFile& model, const SequenceSet& data,
                                   std::optional<double> warmup_s) {
  DynamicNetwork network = model.network();
  const bool observe = model.options.initial_state == InitialState::Observer;
  const Index warmup =
      observe ? static_cast<Index>(
                    std::llround(warmup_s.value_or(default_warmup_s(data.rate_hz)) * data.rate_hz))
              : 0;
  std::vector<Matrix> out;
  for (std::size_t s = 0; s < data.segments(); ++s) {
    const Matrix u = model.normalization.normalize_inputs(data.inputs[s]);
    const Matrix y =
        warmup > 0 ? simulate_observed(
                         network, u, model.normalization.normalize_outputs(data.outputs[s]), warmup)
                   : network.simulate(u);
    out.push_back(model.normalization.denormalize_outputs(y));
  }
  return out;
}

std::vector<Matrix> predict_online(const ModelFile& model, const SequenceSet& data,
                                   const OnlineOptions& options) {
  DynamicNetwork network = model.network();
  OnlineTrainer trainer(network, options);
  std::vector<Matrix> out;
  for (std::size_t s = 0; s < data.segments(); ++s) {
    trainer.reset();
    Matrix y = trainer.run(model.normalization.normalize_inputs(data.inputs[s]),
                           model.normalization.normalize_outputs(data.outputs[s]));
    out.push_back(model.normalization.denormalize_outputs(y));
  }
  return out;
}

std::vector<Matrix> ensemble_mean(std::vector<std::vector<Matrix>> outputs) {
  if (outputs.empty()) throw Error("an ensemble needs at least one model");
  std::vector<Matrix> mean = std::move(outputs.front());
  if (outputs.size() == 1) return mean;
  for (std::size_t m = 1; m < outputs.size(); ++m) {
    for (std::size_t s = 0; s < mean.size(); ++s) mean[s] += outputs[m][s];
  }
  for (auto& segment : mean) segment /= static_cast<double>(outputs.size());
  return mean;
}

EvalMode parse_eval_mode(std::string_view text) {
  if (text == "simulation") return EvalMode::Simulation;
  if (text == "prediction") return EvalMode::Prediction;
  throw Error("unknown evaluation mode '" + std::string(text) +
              "' (expected simulation or prediction)");
}

std::vector<Matrix> model_output(const std::vector<ModelFile>& models, const SequenceSet& data,
                                 EvalMode mode, const OnlineOptions& online,
                                 std::optional<double> warmup_s) {
  std::vector<std::vector<Matrix>> outputs;
  outputs.reserve(models.size());
  for (const auto& m : models) {
    outputs.push_back(mode == EvalMode::Prediction ? predict_online(m, data, online)
                                                   : simulate_model(m, data, warmup_s));
  }
  return ensemble_mean(std::move(outputs));
}

double default_warmup_s(double rate_hz) { return 5.0 / rate_hz; }

double parse_horizon(std::string_view text) {
  if (text == "inf" || text == "infinity") return std::numeric_limits<double>::infinity();
  auto value = parse_double(text);
  if (!value || !(*value > 0) || !std::isfinite(*value)) {
    throw Error("--horizon must be 'inf' or a positive number of seconds (got '" +
                std::string(text) + "')");
  }
  return *value;
}

EvaluationReport evaluate_output(const ModelFile& first_model, const SequenceSet& data,
                                 const std::vector<Matrix>& output, double horizon_s,
                                 std::optional<double> warmup_s, bool residual_tests,
                                 Predictor predictor, double past_s,
                                 const std::vector<ModelFile>* ensemble) {
  EvaluationInput input;
  for (const auto& c : data.output_channels) input.outputs.push_back({c.name, c.unit, c.is_angle});
  for (const auto& c : data.input_channels) input.input_names.push_back(c.name);
  input.inputs = data.inputs;
  input.measured = data.outputs;
  input.model = output;
  EvaluationOptions options;
  options.protocol.rate_hz = data.rate_hz;
  options.protocol.horizon_s = horizon_s;
  options.protocol.warmup_s = warmup_s.value_or(default_warmup_s(data.rate_hz));
  options.protocol.predictor = predictor;
  options.protocol.past_s = past_s;
  options.residual_tests = residual_tests;
  std::unique_ptr<WindowSimulator> simulator;
  if (options.protocol.input_disturbance()) {
    simulator = ensemble ? make_window_simulator(*ensemble, data, warmup_s)
                         : make_window_simulator({first_model}, data, warmup_s);
    input.simulator = simulator.get();
  }
  EvaluationReport report = evaluate(input, first_model.baselines(), options);
  if (report.samples < 2) {
    // Metrics over fewer than two samples are NaN (NRMSE and fit divide by their spread): an
    // error, not a report (the warm-up is never scored).
    Index longest = 0;
    for (const Matrix& y : data.outputs) longest = std::max(longest, y.rows());
    throw Error("nothing to evaluate: " + std::to_string(report.samples) +
                " sample(s) after the warm-up of " + format_double(report.warmup_s) + " s (" +
                std::to_string(report.warmup_samples) + " samples) in " +
                std::to_string(data.segments()) + " segment(s), the longest " +
                std::to_string(longest) +
                " samples; the metrics need 2: give a shorter --warmup or more data");
  }
  return report;
}

}  // namespace anemone::analysis
