#pragma once
// Retraining (`anemone retrain [SWEEP_ID] --mission NEW [--top K]`): the K best configurations of
// a finished sweep (by its rank_by, the mean over its done trials), retrained on new missions,
// each trial warm-started from the parent's model of its configuration and seed
// (analysis::warm_start: the parent's parameters and normalization), evaluated with the parent's
// cross-validation scheme, as a new sweep whose record names the parent.
//
// The new sweep is an ordinary sweep (resumable, any number of workers) whose spec the retrain
// command writes: the parent's [data] settings, [train], [grid], [cv], [eval] and [report] with
// the new missions, and a [retrain] table naming the parent and the chosen configurations. The
// missions: blocked_kfold and leave_one_mission_out run over the new missions; train_test trains
// on the new missions and still tests on the parent's test missions.

#include <map>
#include <string>
#include <vector>

#include "anemone/sweeps/spec.hpp"
#include "anemone/sweeps/store.hpp"
#include "anemone/sweeps/trial.hpp"

namespace anemone::sweeps {

// The spec of the retrain sweep (its text in `text`, parsed back). The parent's held-out test
// missions keep their place under their names now (`current_names`, from current_mission_names;
// a name not in it is its own). Error: the parent has no done trial, `top` < 1, no mission, or
// the scheme cannot run on the missions given.
SweepSpec retrain_spec(const SweepRecord& parent, const std::vector<TrialRecord>& parent_trials,
                       const std::vector<std::string>& missions, int top,
                       const std::map<std::string, std::string>& current_names = {});

// For each configuration and seed of a retrain `spec`, the parent's done trial to start from: the
// one of the same configuration and seed with the best rank_by value over its folds (ties: the
// first in the parent's order), or of the same configuration with any seed when that seed has none.
InitTrials warm_start_trials(const SweepSpec& spec, const SweepSpec& parent_spec,
                             const std::vector<TrialRecord>& parent_trials);

}  // namespace anemone::sweeps
