#include "anemone/analysis/model_file.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <sstream>

#include "anemone/analysis/experiment.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/schema/output_file.hpp"

namespace anemone::analysis {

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
  try {
    s.rate_hz = j.at("rate_hz").get<double>();
    s.inputs = j.at("inputs").get<std::vector<std::string>>();
    s.outputs = j.at("outputs").get<std::vector<std::string>>();
    s.clocks = j.at("clocks").get<std::map<std::string, std::string>>();
    s.max_gap_s = j.at("max_gap_s").get<double>();
    s.derive = j.at("derive").get<std::vector<std::string>>();
    s.derive_window_s = j.value("derive_window_s", 0.5);
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("unreadable dataset settings: ") + e.what());
  }
  return s;
}

std::vector<std::string> derived_channels(const std::vector<std::string>& inputs,
                                          const std::vector<std::string>& outputs) {
  std::vector<std::string> out;
  for (const auto* list : {&inputs, &outputs}) {
    for (const auto& name : *list) {
      if (logger::derived_rate_base(name) && std::find(out.begin(), out.end(), name) == out.end())
        out.push_back(name);
    }
  }
  return out;
}

namespace {

std::string list_text(const std::vector<std::string>& items) {
  return fmt::format("'{}'", fmt::join(items, ","));
}

std::string clocks_text(const std::map<std::string, std::string>& clocks) {
  std::vector<std::string> items;
  items.reserve(clocks.size());
  for (const auto& [stream, clock] : clocks) items.emplace_back(stream).append("=").append(clock);
  return list_text(items);
}

}  // namespace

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

DynamicNetwork ModelFile::network() const {
  DynamicNetwork net(spec);
  net.set_parameters(parameters);
  return net;
}

BaselineModels ModelFile::baselines() const {
  if (!info.contains("baselines")) return {};
  return baselines_from_json(info["baselines"].get<std::string>());
}

namespace {

Checkpoint to_checkpoint(const ModelFile& model) {
  Checkpoint ck;
  ck.spec = model.spec;
  ck.parameters = model.parameters;
  ck.normalization = model.normalization;
  ck.trainer = model.trainer;
  ck.train_options = model.options;
  ck.online_options = model.online;
  ck.state = model.state;
  ck.dataset_settings = model.dataset.to_json().dump();
  ck.metadata = model.info.dump();
  return ck;
}

ModelFile from_checkpoint(Checkpoint ck, const std::string& name) {
  ModelFile model;
  model.spec = std::move(ck.spec);
  model.parameters = std::move(ck.parameters);
  model.normalization = std::move(ck.normalization);
  model.trainer = ck.trainer;
  model.options = ck.train_options;
  model.online = ck.online_options;
  model.state = std::move(ck.state);
  try {
    model.info =
        ck.metadata.empty() ? nlohmann::json::object() : nlohmann::json::parse(ck.metadata);
    model.dataset = DatasetSettings::from_json(nlohmann::json::parse(ck.dataset_settings));
  } catch (const nlohmann::json::exception& e) {
    throw Error(name + ": the model file's settings are unreadable: " + e.what());
  } catch (const Error& e) {
    throw Error(name + ": " + e.what());
  }
  // Files written before the trainer was stated once said "online" in a JSON side field while
  // the archive said batch; the side field wins for them, and is dropped.
  if (model.info.contains("trainer")) {
    if (model.info["trainer"] == "online") model.trainer = TrainerKind::Online;
    model.info.erase("trainer");
  }
  return model;
}

}  // namespace

void save_model_file(const std::string& path, const ModelFile& model, ArchiveFormat format) {
  save_checkpoint(path, to_checkpoint(model), format);
}

namespace {

constexpr const char* kEnsembleMagic = "anemone-ensemble";

std::string read_file(const std::string& path) {
  if (std::filesystem::is_directory(path))
    throw Error(path + " is a folder, not a model file (train --out writes one)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open model file " + path + ": " + std::strerror(errno));
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

bool starts_with_ensemble(const std::string& content) {
  return content.rfind(std::string(kEnsembleMagic) + " ", 0) == 0;
}

}  // namespace

ModelFile load_model_file(const std::string& path) {
  const std::string content = read_file(path);  // one read, for the check and the model
  if (starts_with_ensemble(content)) {
    throw Error(path +
                " holds an ensemble of models (train --seeds); eval, predict, report "
                "and model show read it, --resume and export take one model");
  }
  return model_file_from_bytes(content, path);
}

void save_models(const std::string& path, const std::vector<ModelFile>& models,
                 ArchiveFormat format) {
  if (models.empty()) throw Error(path + ": no model to write");
  if (models.size() == 1) return save_model_file(path, models.front(), format);
  std::string bytes = std::string(kEnsembleMagic) + " 1 " + std::to_string(models.size()) + "\n";
  for (const ModelFile& m : models) {
    const std::string member = model_file_bytes(m, format);
    bytes += std::to_string(member.size()) + "\n" + member;
  }
  schema::replace_file(path, bytes);
}

std::vector<ModelFile> load_models(const std::string& path) {
  const std::string content = read_file(path);
  if (!starts_with_ensemble(content)) return {model_file_from_bytes(content, path)};
  std::size_t pos = content.find('\n');
  std::istringstream header(content.substr(0, pos));
  std::string magic, version;
  std::int64_t count = 0;
  header >> magic >> version >> count;
  if (version != "1") {
    throw Error(path + " is an ensemble file of format version '" + version +
                "'; this anemone reads version 1");
  }
  if (pos == std::string::npos || count < 1 || count > 100000)
    throw Error(path + ": malformed ensemble header");
  std::vector<ModelFile> models;
  ++pos;
  for (std::int64_t i = 0; i < count; ++i) {
    const std::string member =
        path + " (member " + std::to_string(i + 1) + " of " + std::to_string(count) + ")";
    const std::size_t eol = content.find('\n', pos);
    const auto size =
        eol == std::string::npos ? std::nullopt : parse_int(content.substr(pos, eol - pos));
    if (!size || *size < 0 || content.size() - (eol + 1) < static_cast<std::size_t>(*size))
      throw Error(member + " is truncated or damaged");
    models.push_back(
        model_file_from_bytes(content.substr(eol + 1, static_cast<std::size_t>(*size)), member));
    pos = eol + 1 + static_cast<std::size_t>(*size);
  }
  if (pos != content.size()) {
    throw Error(path + " has " + std::to_string(content.size() - pos) +
                " bytes after its last member (damaged)");
  }
  return models;
}

std::string model_file_bytes(const ModelFile& model, ArchiveFormat format) {
  return checkpoint_to_bytes(to_checkpoint(model), format);
}

ModelFile model_file_from_bytes(const std::string& bytes, const std::string& name) {
  return from_checkpoint(checkpoint_from_bytes(bytes, name), name);
}

std::vector<ModelFile> load_ensemble(const std::vector<std::string>& paths) {
  if (paths.empty()) throw Error("no model given (--model FILE)");
  std::vector<ModelFile> models;
  std::vector<std::string> names;  // the file each member came from
  for (const auto& path : paths) {
    for (ModelFile& m : load_models(path)) {
      models.push_back(std::move(m));
      names.push_back(path);
    }
  }
  const DatasetSettings& first = models.front().dataset;
  for (std::size_t i = 1; i < models.size(); ++i) {
    if (auto d = first_difference(first, models[i].dataset)) {
      throw Error(names[i] + ": differs from the first model " + names.front() + " in its " +
                  (*d)[0] + ": " + (*d)[1] + " against " + (*d)[2] +
                  " (the models of an ensemble must share channels and dataset settings)");
    }
  }
  return models;
}

}  // namespace anemone::analysis
