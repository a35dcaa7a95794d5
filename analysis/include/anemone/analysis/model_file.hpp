#pragma once
// Model files: a trained network with everything needed to use it on a new mission (the
// dataset settings it was trained with, the normalization, the baselines fitted on the same
// training data) or to continue its training (options and trainer state). One model file is
// one checkpoint archive (checkpoint.hpp): the file API writes it atomically, the bytes API
// gives the same bytes for a sweep's database or a message, with the same header and hash check
// on the way back.
//
// Errors: anemone::Error naming the file (or the `name` given for bytes) and the problem.

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "anemone/analysis/baselines.hpp"
#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/checkpoint.hpp"
#include "anemone/analysis/network.hpp"
#include "anemone/analysis/normalization.hpp"
#include "anemone/analysis/online_trainer.hpp"
#include "anemone/logger/dataset.hpp"

namespace anemone::analysis {

// How a mission becomes model data: recorded in the model file so that eval and predict
// synchronize a new mission exactly the way the training missions were.
struct DatasetSettings {
  double rate_hz = 0.0;
  std::vector<std::string> inputs;
  std::vector<std::string> outputs;
  std::map<std::string, std::string> clocks;  // stream -> "receive" | "source" (given ones)
  double max_gap_s = 1.0;
  std::vector<std::string> derive;  // derived rate channels needed by inputs/outputs
  double derive_window_s = 0.5;

  logger::SyncOptions sync_options() const;
  // Every field, keys sorted: the canonical form (a sweep trial's key hashes its dump()).
  nlohmann::json to_json() const;
  // Error naming the missing or mistyped field.
  static DatasetSettings from_json(const nlohmann::json& j);
};

// The channels of `inputs` and `outputs` that the synchronizer derives (<channel>_rate, the rule
// of logger::derived_rate_base), in order, each once.
std::vector<std::string> derived_channels(const std::vector<std::string>& inputs,
                                          const std::vector<std::string>& outputs);

// The first setting in which `b` differs from `a`, as {what, b's value, a's value}; nothing when
// they agree. Doubles compare exactly (they round-trip through the model file's JSON).
std::optional<std::array<std::string, 3>> first_difference(const DatasetSettings& a,
                                                           const DatasetSettings& b);

// A trained model as stored in a model file.
struct ModelFile {
  NetworkSpec spec;
  Vector parameters;  // the model (for a finished batch training: the best epoch's)
  Normalization normalization;
  DatasetSettings dataset;
  TrainerKind trainer = TrainerKind::Batch;  // which trainer produced the parameters
  TrainOptions options;
  OnlineOptions online;  // the online trainer's settings (trainer == Online)
  TrainerState state;    // the batch trainer's state, for --resume
  // Provenance and results: "missions", "datasets" (hashes), "exclude", "horizon_s",
  // "baselines" (JSON text), "summary" (the training summary), "online" (online run).
  nlohmann::json info = nlohmann::json::object();

  DynamicNetwork network() const;
  BaselineModels baselines() const;
};

// The model as `model show --json` prints it: architecture (per layer and neuron its poles,
// and with `with_coefficients` w, bias, b, a and g), normalization, dataset settings,
// provenance, training summary, recipe choice and the main training options.
nlohmann::json model_to_json(const ModelFile& model, bool with_coefficients);

void save_model_file(const std::string& path, const ModelFile& model,
                     ArchiveFormat format = ArchiveFormat::Binary);
ModelFile load_model_file(const std::string& path);
std::string model_file_bytes(const ModelFile& model, ArchiveFormat format = ArchiveFormat::Binary);
ModelFile model_file_from_bytes(const std::string& bytes, const std::string& name);

// Several models in one file (`train --seeds 1-16`): a first line
// "anemone-ensemble 1 <count>", then per member a line with its size in bytes and that many bytes
// of a model file (its own header and SHA-256). One model is written as a plain model file.
// load_models() reads either kind: one model, or the members in order; a truncated or damaged
// ensemble is an Error naming the file and the member. load_model_file() refuses an ensemble
// file (naming load_models' commands: eval, predict, model show).
void save_models(const std::string& path, const std::vector<ModelFile>& models,
                 ArchiveFormat format = ArchiveFormat::Binary);
std::vector<ModelFile> load_models(const std::string& path);

// The models of an ensemble (`eval` / `predict` with several --model, each file one model or an
// ensemble file whose members are taken in order): loaded in the order given. Every model must
// record the same dataset settings as the first one, so that one synchronized mission serves them
// all and their outputs can be averaged channel by channel. Throws anemone::Error when `paths` is
// empty, a file cannot be loaded, or a model's settings differ from the first model's: the message
// names both files and the first differing setting with both values.
std::vector<ModelFile> load_ensemble(const std::vector<std::string>& paths);

}  // namespace anemone::analysis
