#pragma once
// Shared pieces of the commands that train and use models (train, eval, predict, model, bench,
// demo): dataset settings recorded in a model file, loading missions as sequences with them,
// and the model file itself.

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "anemone/analysis/baselines.hpp"
#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/experiment.hpp"
#include "anemone/analysis/network.hpp"
#include "anemone/analysis/normalization.hpp"
#include "anemone/logger/dataset.hpp"
#include "context.hpp"

namespace anemone::cli {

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
  nlohmann::json to_json() const;
  static DatasetSettings from_json(const nlohmann::json& j);
};

// Splits "a,b,c" (empty items dropped).
std::vector<std::string> split_list(const std::string& text);
// "a,b,c" from its items (the inverse of split_list for non-empty items).
std::string join_list(const std::vector<std::string>& items);
// "inf" (or "infinity") -> infinity; otherwise a positive number of seconds; Error otherwise.
double parse_horizon(const std::string& text);

// The sequences of the named missions. With `dataset_hash` the stored dataset is used (one
// mission only); otherwise each mission is synchronized with `settings` and the dataset stored
// (idempotent by content hash). `hashes` receives the dataset hash per mission.
analysis::SequenceSet load_sequences(const Context& ctx, const std::vector<std::string>& missions,
                                     const DatasetSettings& settings,
                                     const std::string& dataset_hash,
                                     std::vector<std::string>* hashes = nullptr);

// A trained model as stored in a model file.
struct ModelFile {
  analysis::NetworkSpec spec;
  analysis::Vector parameters;
  analysis::Normalization normalization;
  analysis::TrainOptions options;
  analysis::TrainerState state;  // for --resume
  nlohmann::json info;           // dataset settings, baselines, training summary, trainer kind

  analysis::DynamicNetwork network() const;
  DatasetSettings settings() const { return DatasetSettings::from_json(info.at("dataset")); }
  analysis::BaselineModels baselines() const;
};

void save_model_file(const std::string& path, const ModelFile& model,
                     const std::string& format = "binary");
ModelFile load_model_file(const std::string& path);

// The models of an ensemble (`eval` / `predict` with several --model): loaded in the order
// given. Every model must record the same dataset settings as the first one (inputs, outputs,
// rate, clocks, gap threshold, derived channels and their window), so that one synchronized
// mission serves them all and their outputs can be averaged channel by channel. Throws
// anemone::Error when `paths` is empty, a file cannot be loaded (load_model_file's errors), or a
// model's settings differ from the first model's: the message names both files and the first
// differing setting with both values.
std::vector<ModelFile> load_ensemble(const std::vector<std::string>& paths);

// Normalizes every segment of `set` into trainer sequences.
std::vector<analysis::Sequence> normalized_sequences(const analysis::SequenceSet& set,
                                                     const analysis::Normalization& norm);

}  // namespace anemone::cli
