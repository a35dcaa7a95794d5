#pragma once
// One training, as `train`, each member of `train --seeds`, a sweep trial and a retrain trial
// run it (DESIGN.md, the data path's "train"), so that a trial and its train_command cannot
// drift apart:
//
//   options   the given options, or with a warm start those warm_start_options() resolves
//   data      loaded for the options' dataset settings (a resumed checkpoint's own), exclusions
//             applied
//   choice    --recipe auto / --linear-outputs auto (choose_recipe), unless resuming, warm-
//             starting or given one already made
//   model     new_model() (or resume_model() of the checkpoint), the given options recorded,
//             the choice recorded, the warm start applied
//   fit       fit_model()
//
// What stays with the caller: where the data and checkpoints are stored, and what is printed.
// Errors: anemone::Error as the steps above throw them. Threading: none of its own.

#include <functional>
#include <string>
#include <vector>

#include "anemone/analysis/pipeline.hpp"

namespace anemone::analysis {

struct TrainRequest {
  TrainOptionValues given;         // the options as given (command line, trial configuration)
  std::vector<TimeRange> exclude;  // mission time left out of the training data
  std::vector<std::string> missions;
  int threads = 1;
  // The training sequences for `settings` (exclusions not yet applied), their datasets' hashes
  // in `hashes`. Required.
  std::function<SequenceSet(const DatasetSettings& settings, std::vector<std::string>& hashes)>
      load;
  const ModelFile* warm_start = nullptr;  // start from its parameters (train --warm-start)
  const ModelFile* resume = nullptr;      // continue this checkpoint instead of a new model
  const RecipeChoice* choice = nullptr;   // a choice made already (an ensemble's first member)
  // The baselines JSON already fitted on these data (a sweep's cache, an ensemble's first
  // member), or empty to fit them.
  std::function<std::string(const SequenceSet& data)> baselines;
  TrainCallbacks callbacks;  // log and on_epoch, during the choice and the training
  std::function<void(const RecipeChoice&)> on_choice;  // after a choice that ran its folds
  // The model built (its options as trained: `options`), before the fit starts; the reference
  // stays valid until train() returns.
  std::function<void(const ModelFile& model, const SequenceSet& data,
                     const TrainOptionValues& options)>
      on_start;
  // After each step: "data", "choice" (when it ran), "baselines", "model", "fit".
  std::function<void(const char* phase)> on_phase;
};

struct TrainResult {
  ModelFile model;  // trained (status in summary); empty when interrupted_choosing
  TrainSummary summary;
  RecipeChoice choice;                // the choice made or given (selected() false when none)
  TrainOptionValues options;          // the options trained with (a warm start's resolved ones)
  bool interrupted_choosing = false;  // a callback stopped the choice: no model
};

TrainResult train(const TrainRequest& request);

// A checkpoint of `model` in training: its parameters and trainer state from `state`.
ModelFile checkpoint_of(const ModelFile& model, const TrainerState& state);

}  // namespace anemone::analysis
