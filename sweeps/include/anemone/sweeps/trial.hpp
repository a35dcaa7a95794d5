#pragma once
// A trial: exactly one `anemone train` of one configuration on one fold's training data with
// one seed, then `anemone eval` of the model on the fold's test data at every horizon of the
// spec, through the same library calls (analysis/pipeline.hpp). Its key is the SHA-256 of what
// determines its numbers: the numerics version, the dataset hash of every mission it reads, the
// fully resolved configuration (every train option, defaults filled in, so a changed default is
// a new key), the fold, the seed and the evaluation settings.
//
// Threading: run_trial() reads `data` only; several trials run at once on different threads.

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/sweeps/folds.hpp"
#include "anemone/sweeps/spec.hpp"

namespace anemone::sweeps {

// Bump when a change alters any trial's numbers (the engine, the evaluation, the defaults'
// meaning), so that old results are never mixed with new ones under one key.
inline constexpr int kNumericsVersion = 3;  // 2: --init linear, --initial-state observer;
                                            // 3: the linear start from all training data

struct TrialSpec {
  std::string key;
  int configuration = 0;              // index into SweepSpec::configurations()
  analysis::TrainOptionValues given;  // the spec's options for it, seed included
  analysis::TrainOptionValues resolved;
  Fold fold;
  std::uint64_t seed = 1;
  std::string train_command;  // `anemone train ...` without --db and --out
  // A retrain trial: the parent sweep's trial whose model it starts from (warm start; part of
  // the key). Empty: a seeded initialization.
  std::string init_trial;
  // Relative training cost (FLOPs per sample step x maximum epochs): workers take the dearest
  // pending trials first, so that no long trial is left alone at the end (results do not
  // depend on the order).
  double cost = 0.0;
};

// (configuration index, seed) -> the key of the trial whose model a retrain trial starts from.
using InitTrials = std::map<std::pair<int, std::uint64_t>, std::string>;

// Every trial of `spec`: configurations, then folds, then seeds (the sweep's order).
// `dataset_hashes`: mission -> dataset hash. `init`: a retrain sweep's warm starts (every
// configuration and seed must have one).
std::vector<TrialSpec> plan_trials(const SweepSpec& spec, const std::vector<Fold>& folds,
                                   const std::map<std::string, std::string>& dataset_hashes,
                                   const InitTrials& init = {});

// The command line of a trial's training: `anemone train --mission M ... --exclude ... --OPTION
// VALUE ...` with the spec's options (the rest take their defaults, as in the trial), values
// quoted for a POSIX shell where needed.
std::string train_command(const analysis::TrainOptionValues& given, const Fold& fold);

// What a finished trial produced.
// NOLINTNEXTLINE(bugprone-exception-escape): false positive for any struct with a json member
struct TrialOutcome {
  bool done = false;         // false: failed, with `reason`
  std::string reason;        // "non-finite loss: ...", "diverged: ...", an exception's text
  nlohmann::json result;     // metrics, baselines, parameters, epochs_run, best_epoch, seconds
  nlohmann::json curve;      // the learning curve {"train": [...], "val": [...]}
  std::string model;         // the model file's bytes (done only)
  bool interrupted = false;  // the callback asked to stop: nothing to store
};

struct TrialCallbacks {
  // After every epoch; `checkpoint()` builds the model as it could be checkpointed (parameters
  // and trainer state current; a copy, so call it only when saving). Return false to stop the
  // trial (it is then neither done nor failed).
  std::function<bool(const analysis::EpochReport&,
                     const std::function<analysis::ModelFile()>& checkpoint)>
      on_epoch;
};

// The baselines of each fold's training data, fitted once per fold and shared by its trials (the
// same data give the same baselines: the result equals fitting them in every trial).
// Thread-safe.
class BaselineCache {
 public:
  std::string get(const Fold& fold, const analysis::SequenceSet& train_data);

  // Sharing fits between processes (the MPI ranks): a fold's key (its training missions and
  // exclusions), the fit when there is one, and a fit made elsewhere (kept unless one is here).
  static std::string key(const Fold& fold);
  std::optional<std::string> find(const std::string& key);
  void put(const std::string& key, const std::string& json);

 private:
  struct Entry {
    std::once_flag once;
    std::string json;
    std::atomic<bool> ready{false};
  };
  std::shared_ptr<Entry> entry(const std::string& key);
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<Entry>> by_fold_;  // train missions, exclusions -> fit
};

// Runs one trial on `data` (every mission's sequences, as load_sequences gives them), from
// `resume` (a checkpoint of the same trial) when given, else warm-started from `init` (the model
// of trial.init_trial; required when that is set).
TrialOutcome run_trial(const TrialSpec& trial, const SweepSpec& spec,
                       const std::map<std::string, analysis::SequenceSet>& data,
                       const std::map<std::string, std::string>& dataset_hashes,
                       const TrialCallbacks& callbacks = {},
                       const analysis::ModelFile* resume = nullptr,
                       BaselineCache* baselines = nullptr,
                       const analysis::ModelFile* init = nullptr);

// The checkpoint a claimed trial resumes from: `bytes` decoded, or nothing when there are none
// or they are damaged; then `warning` (when given) says so ("trial KEY: its checkpoint is
// damaged (...); the trial starts afresh"), so that a runner logs it instead of dropping it.
std::optional<analysis::ModelFile> decode_checkpoint(const std::string& bytes,
                                                     const std::string& key,
                                                     std::string* warning = nullptr);

// What a runner logs when TrialStore::finish() refused a result: the trial's lease passed to
// another worker meanwhile (`where`: "" or " on rank N").
std::string lost_lease_warning(const std::string& key, const std::string& where = "");

// The sequences of `missions` from `data`, appended in the order given (as load_sequences does).
analysis::SequenceSet gather(const std::map<std::string, analysis::SequenceSet>& data,
                             const std::vector<std::string>& missions);

}  // namespace anemone::sweeps
