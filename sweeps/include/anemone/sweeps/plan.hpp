#pragma once
// `sweep plan`'s estimate (docs/sweeps.md, "Planning"): seconds per training epoch of each
// configuration from a short run of the real trainer on the first fold's training data. The
// cheapest and the dearest configuration (by FLOPs per sample step) are timed for a few epochs,
// the others interpolated linearly in FLOPs; one full training of the cheapest says what share
// of its maximum epochs early stopping leaves, and is taken as every trial's share.
//
// Errors: anemone::Error from the trainer. Threading: runs on the calling thread.

#include <string>
#include <vector>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/sweeps/runner.hpp"

namespace anemone::sweeps {

struct ConfigurationEstimate {
  analysis::TrainOptionValues configuration;  // resolved (every option)
  std::string label;                          // configuration_label
  int parameters = 0;
  int epochs = 0;        // its maximum
  double epoch_s = 0.0;  // seconds per epoch
  double trial_s = 0.0;  // one trial at its maximum epochs, set-up and evaluation included
};

struct SweepEstimate {
  std::vector<ConfigurationEstimate> configurations;  // the spec's order
  double fixed_s = 0.0;     // per trial: set-up and evaluation, measured on the cheapest one
  double per_fold_s = 0.0;  // the baselines' fit, once per fold
  // The share of its maximum epochs that one full training of the cheapest configuration ran
  // before early stopping ended it (1 without early stopping).
  double epoch_share = 1.0;
  double expected_cpu_s = 0.0;     // every trial at epoch_share of its epochs
  double upper_bound_cpu_s = 0.0;  // every trial at all its epochs

  double expected_s(int workers) const { return expected_cpu_s / workers; }
  double upper_bound_s(int workers) const { return upper_bound_cpu_s / workers; }
};

SweepEstimate estimate_sweep(const PreparedSweep& sweep, int calibration_epochs);

}  // namespace anemone::sweeps
