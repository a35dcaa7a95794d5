#include "anemone/analysis/normalization.hpp"

#include <cmath>

#include "anemone/schema/error.hpp"

namespace anemone::analysis {

namespace {

void fit_columns(const std::vector<Matrix>& parts, const std::vector<ChannelInfo>& channels,
                 const char* what, Vector& mean, Vector& std) {
  if (parts.empty())
    throw Error(std::string("normalization needs at least one ") + what + " sequence");
  const Index n = parts.front().cols();
  Index N = 0;
  mean = Vector::Zero(n);
  for (const Matrix& p : parts) {
    if (p.cols() != n) throw Error(std::string(what) + " sequences have different channel counts");
    for (Index c = 0; c < n; ++c) {
      if (!p.col(c).allFinite()) {
        const std::string name =
            c < static_cast<Index>(channels.size()) ? channels[c].name : std::to_string(c);
        throw Error(std::string(what) + " channel " + name + " has non-finite values");
      }
    }
    mean += p.colwise().sum().transpose();
    N += p.rows();
  }
  if (N == 0) throw Error(std::string("normalization needs at least one ") + what + " sample");
  mean /= static_cast<double>(N);
  // Two passes (sum of squared deviations) rather than E[x^2] - E[x]^2, which cancels badly for
  // channels with a large offset such as an unwrapped heading.
  Vector ss = Vector::Zero(n);
  for (const Matrix& p : parts)
    ss += (p.rowwise() - mean.transpose()).colwise().squaredNorm().transpose();
  std = (ss / static_cast<double>(N)).cwiseSqrt();
  for (Index c = 0; c < n; ++c) {
    if (!(std[c] >= 1e-12 * std::max(1.0, std::abs(mean[c])))) std[c] = 1.0;
  }
}

}  // namespace

Normalization Normalization::fit(const std::vector<Matrix>& inputs,
                                 const std::vector<Matrix>& outputs,
                                 std::vector<ChannelInfo> input_channels,
                                 std::vector<ChannelInfo> output_channels) {
  Normalization n;
  fit_columns(inputs, input_channels, "input", n.input_mean, n.input_std);
  fit_columns(outputs, output_channels, "output", n.output_mean, n.output_std);
  n.input_channels = std::move(input_channels);
  n.output_channels = std::move(output_channels);
  return n;
}

Matrix Normalization::normalize_inputs(const ConstMatrixRef& x) const {
  return ((x.rowwise() - input_mean.transpose()).array().rowwise() / input_std.transpose().array())
      .matrix();
}

Matrix Normalization::normalize_outputs(const ConstMatrixRef& y) const {
  return ((y.rowwise() - output_mean.transpose()).array().rowwise() /
          output_std.transpose().array())
      .matrix();
}

Matrix Normalization::denormalize_outputs(const ConstMatrixRef& z) const {
  return ((z.array().rowwise() * output_std.transpose().array()).rowwise() +
          output_mean.transpose().array())
      .matrix();
}

}  // namespace anemone::analysis
