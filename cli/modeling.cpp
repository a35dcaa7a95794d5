#include "modeling.hpp"

#include <array>
#include <cmath>
#include <limits>

#include "anemone/analysis/checkpoint.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::cli {

std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> out;
  std::string item;
  for (char c : text) {
    if (c == ',') {
      if (!item.empty()) out.push_back(item);
      item.clear();
    } else if (c != ' ') {
      item.push_back(c);
    }
  }
  if (!item.empty()) out.push_back(item);
  return out;
}

std::string join_list(const std::vector<std::string>& items) {
  std::string text;
  for (const auto& item : items) text += (text.empty() ? "" : ",") + item;
  return text;
}

double parse_horizon(const std::string& text) {
  if (text == "inf" || text == "infinity") return std::numeric_limits<double>::infinity();
  auto value = parse_double(text);
  if (!value || !(*value > 0) || !std::isfinite(*value)) {
    throw Error("--horizon must be 'inf' or a positive number of seconds (got '" + text + "')");
  }
  return *value;
}

logger::SyncOptions DatasetSettings::sync_options() const {
  logger::SyncOptions o;
  o.rate_hz = rate_hz;
  for (const auto& [stream, clock] : clocks) o.clocks[stream] = logger::parse_clock(clock);
  o.max_gap_s = max_gap_s;
  o.derive = derive;
  o.derive_window_s = derive_window_s;
  return o;
}

nlohmann::json DatasetSettings::to_json() const {
  return {{"rate_hz", rate_hz},
          {"inputs", inputs},
          {"outputs", outputs},
          {"clocks", clocks},
          {"max_gap_s", max_gap_s},
          {"derive", derive},
          {"derive_window_s", derive_window_s}};
}

DatasetSettings DatasetSettings::from_json(const nlohmann::json& j) {
  DatasetSettings s;
  s.rate_hz = j.at("rate_hz").get<double>();
  s.inputs = j.at("inputs").get<std::vector<std::string>>();
  s.outputs = j.at("outputs").get<std::vector<std::string>>();
  s.clocks = j.at("clocks").get<std::map<std::string, std::string>>();
  s.max_gap_s = j.at("max_gap_s").get<double>();
  s.derive = j.at("derive").get<std::vector<std::string>>();
  s.derive_window_s = j.value("derive_window_s", 0.5);
  return s;
}

analysis::SequenceSet load_sequences(const Context& ctx, const std::vector<std::string>& missions,
                                     const DatasetSettings& settings,
                                     const std::string& dataset_hash,
                                     std::vector<std::string>* hashes) {
  if (missions.empty()) throw Error("no mission given (--mission NAME)");
  if (!dataset_hash.empty() && missions.size() > 1) {
    throw Error("--dataset names one dataset: give exactly one --mission with it");
  }
  auto db = ctx.open_db();
  logger::MissionStore store(db);
  analysis::SequenceSet all;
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
    ctx.log("mission " + name + ": dataset " + dataset.hash.substr(0, 12) + ", " +
            std::to_string(dataset.segments.size()) + " segment(s), " +
            std::to_string(dataset.samples()) + " samples at " + format_double(dataset.rate_hz) +
            " Hz");
    all.append(analysis::extract_sequences(dataset, settings.inputs, settings.outputs));
  }
  return all;
}

std::vector<analysis::Sequence> normalized_sequences(const analysis::SequenceSet& set,
                                                     const analysis::Normalization& norm) {
  std::vector<analysis::Sequence> out;
  for (std::size_t s = 0; s < set.segments(); ++s) {
    out.push_back({norm.normalize_inputs(set.inputs[s]), norm.normalize_outputs(set.outputs[s])});
  }
  return out;
}

analysis::DynamicNetwork ModelFile::network() const {
  analysis::DynamicNetwork net(spec);
  net.set_parameters(parameters);
  return net;
}

analysis::BaselineModels ModelFile::baselines() const {
  if (!info.contains("baselines")) return {};
  return analysis::baselines_from_json(info["baselines"].get<std::string>());
}

void save_model_file(const std::string& path, const ModelFile& model, const std::string& format) {
  analysis::Checkpoint ck;
  ck.spec = model.spec;
  ck.parameters = model.parameters;
  ck.normalization = model.normalization;
  ck.trainer = analysis::TrainerKind::Batch;
  ck.train_options = model.options;
  ck.state = model.state;
  ck.dataset_settings = model.info.at("dataset").dump();
  nlohmann::json metadata = model.info;
  metadata.erase("dataset");
  ck.metadata = metadata.dump();
  analysis::save_checkpoint(path, ck, analysis::parse_archive_format(format));
}

ModelFile load_model_file(const std::string& path) {
  analysis::Checkpoint ck = analysis::load_checkpoint(path);
  ModelFile model;
  model.spec = std::move(ck.spec);
  model.parameters = std::move(ck.parameters);
  model.normalization = std::move(ck.normalization);
  model.options = ck.train_options;
  model.state = std::move(ck.state);
  try {
    model.info =
        ck.metadata.empty() ? nlohmann::json::object() : nlohmann::json::parse(ck.metadata);
    model.info["dataset"] = nlohmann::json::parse(ck.dataset_settings);
    DatasetSettings::from_json(model.info.at("dataset"));
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": the model file's dataset settings are unreadable: " + e.what());
  }
  return model;
}

namespace {

std::string list_text(const std::vector<std::string>& items) {
  return "'" + join_list(items) + "'";
}

std::string clocks_text(const std::map<std::string, std::string>& clocks) {
  std::vector<std::string> items;
  for (const auto& [stream, clock] : clocks) items.push_back(stream + "=" + clock);
  return list_text(items);
}

// The first setting in which `b` differs from `a`, as {what, b's value, a's value}; nothing
// when they agree. Doubles compare exactly: they were parsed from the same kind of text
// and stored in JSON, which round-trips.
std::optional<std::array<std::string, 3>> first_difference(const DatasetSettings& a,
                                                           const DatasetSettings& b) {
  if (a.inputs != b.inputs) return {{"inputs", list_text(b.inputs), list_text(a.inputs)}};
  if (a.outputs != b.outputs) return {{"outputs", list_text(b.outputs), list_text(a.outputs)}};
  if (a.rate_hz != b.rate_hz) {
    return {{"rate (Hz)", format_double(b.rate_hz), format_double(a.rate_hz)}};
  }
  if (a.clocks != b.clocks) return {{"clocks", clocks_text(b.clocks), clocks_text(a.clocks)}};
  if (a.max_gap_s != b.max_gap_s) {
    return {{"gap threshold (s)", format_double(b.max_gap_s), format_double(a.max_gap_s)}};
  }
  if (a.derive != b.derive) {
    return {{"derived channels", list_text(b.derive), list_text(a.derive)}};
  }
  if (a.derive_window_s != b.derive_window_s) {
    return {{"derivative window (s)", format_double(b.derive_window_s),
             format_double(a.derive_window_s)}};
  }
  return std::nullopt;
}

}  // namespace

std::vector<ModelFile> load_ensemble(const std::vector<std::string>& paths) {
  if (paths.empty()) throw Error("no model given (--model FILE)");
  std::vector<ModelFile> models;
  models.reserve(paths.size());
  for (const auto& path : paths) models.push_back(load_model_file(path));
  const DatasetSettings first = models.front().settings();
  for (std::size_t i = 1; i < models.size(); ++i) {
    if (auto d = first_difference(first, models[i].settings())) {
      throw Error(paths[i] + ": differs from the first model " + paths.front() + " in its " +
                  (*d)[0] + ": " + (*d)[1] + " against " + (*d)[2] +
                  " (the models of an ensemble must share channels and dataset settings)");
    }
  }
  return models;
}

}  // namespace anemone::cli
