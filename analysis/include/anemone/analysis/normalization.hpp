#pragma once
// Per-channel normalization of network inputs and outputs, fitted on training data only.
//
// The network works on z = (x - mean) / std per channel; metrics and exported predictions are
// in physical units (denormalize_outputs). Angle channels (heading, degrees) arrive unwrapped
// from the synchronizer and are normalized like any other channel; the flag is carried so that
// the evaluation wraps their errors. Threading: immutable after fit, safe to share.

#include <string>
#include <vector>

#include "anemone/analysis/eigen.hpp"

namespace anemone::analysis {

struct ChannelInfo {
  std::string name;
  std::string unit;
  bool is_angle = false;
  bool operator==(const ChannelInfo&) const = default;
};

struct Normalization {
  std::vector<ChannelInfo> input_channels;
  std::vector<ChannelInfo> output_channels;
  Vector input_mean, input_std;    // one entry per input channel
  Vector output_mean, output_std;  // one entry per output channel

  // Pooled mean and population standard deviation (1/N) of every column over all the given
  // sequences (samples x channels each). A channel whose standard deviation is below
  // 1e-12 * max(1, |mean|) (constant in the training data) gets std = 1, so that it maps to a
  // finite value. Non-finite values are an error (anemone::Error names the channel).
  static Normalization fit(const std::vector<Matrix>& inputs, const std::vector<Matrix>& outputs,
                           std::vector<ChannelInfo> input_channels = {},
                           std::vector<ChannelInfo> output_channels = {});

  Matrix normalize_inputs(const ConstMatrixRef& physical) const;
  Matrix normalize_outputs(const ConstMatrixRef& physical) const;
  Matrix denormalize_outputs(const ConstMatrixRef& normalized) const;
};

}  // namespace anemone::analysis
