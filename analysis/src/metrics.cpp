// Metrics and residual tests (formulas in metrics.hpp and docs/evaluation.md).

#include "anemone/analysis/metrics.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace anemone::analysis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The error of one sample as the metrics see it.
double sample_error(double measured, double reported, bool is_angle) {
  const double e = reported - measured;
  return is_angle ? wrap_degrees(e) : e;
}

// The evaluated rows of one column of every segment, concatenated in segment order.
Eigen::VectorXd gather(const std::vector<Eigen::MatrixXd>& segments,
                       const std::vector<SampleMask>& evaluated, Eigen::Index column) {
  Eigen::Index n = 0;
  for (const SampleMask& mask : evaluated) n += mask.count();
  Eigen::VectorXd out(n);
  Eigen::Index at = 0;
  for (std::size_t s = 0; s < segments.size(); ++s) {
    for (Eigen::Index k = 0; k < segments[s].rows(); ++k) {
      if (evaluated[s](k)) out(at++) = segments[s](k, column);
    }
  }
  assert(at == n);
  return out;
}

}  // namespace

double wrap_degrees(double difference_deg) {
  if (!std::isfinite(difference_deg)) return difference_deg;
  // std::remainder is exact and lands in [-180, 180]; -180 belongs to the other end.
  double w = std::remainder(difference_deg, 360.0);
  if (w <= -180.0) w += 360.0;
  return w;
}

ChannelMetrics channel_metrics(const Eigen::Ref<const Eigen::VectorXd>& measured,
                               const Eigen::Ref<const Eigen::VectorXd>& reported, bool is_angle) {
  assert(measured.size() == reported.size());
  ChannelMetrics m;
  const Eigen::Index n = measured.size();
  m.samples = n;
  if (n == 0) {
    m.rmse = m.nrmse = m.ratio = m.fit_pct = m.max_abs = m.mean_error = m.mean_y = m.std_y = kNaN;
    return m;
  }
  Eigen::VectorXd e(n);
  for (Eigen::Index k = 0; k < n; ++k) e(k) = sample_error(measured(k), reported(k), is_angle);
  const double count = static_cast<double>(n);
  m.mean_y = measured.mean();
  // Two-pass spread: accurate even when the mean is large against the variation (depth offsets,
  // unwrapped headings of thousands of degrees).
  const double spread = (measured.array() - m.mean_y).matrix().norm();
  const double error_norm = e.norm();
  m.rmse = error_norm / std::sqrt(count);
  m.std_y = spread / std::sqrt(count);
  m.max_abs = e.cwiseAbs().maxCoeff();
  m.mean_error = e.mean();
  if (spread > 0.0) {
    m.ratio = error_norm / spread;
    m.nrmse = m.rmse / m.std_y;
    m.fit_pct = 100.0 * (1.0 - m.ratio);
  } else {
    m.ratio = m.nrmse = m.fit_pct = kNaN;
  }
  return m;
}

std::vector<ChannelMetrics> pooled_metrics(const std::vector<Eigen::MatrixXd>& measured,
                                           const std::vector<Eigen::MatrixXd>& reported,
                                           const std::vector<SampleMask>& evaluated,
                                           const std::vector<bool>& is_angle) {
  assert(measured.size() == reported.size() && measured.size() == evaluated.size());
  std::vector<ChannelMetrics> out;
  out.reserve(is_angle.size());
  for (std::size_t c = 0; c < is_angle.size(); ++c) {
    const auto column = static_cast<Eigen::Index>(c);
    out.push_back(channel_metrics(gather(measured, evaluated, column),
                                  gather(reported, evaluated, column), is_angle[c]));
  }
  return out;
}

ResidualTest residual_test(const std::vector<Eigen::MatrixXd>& measured,
                           const std::vector<Eigen::MatrixXd>& reported,
                           const std::vector<Eigen::MatrixXd>& inputs,
                           const std::vector<SampleMask>& evaluated, Eigen::Index channel,
                           bool is_angle, int max_lag) {
  assert(measured.size() == reported.size() && measured.size() == evaluated.size());
  assert(inputs.size() == measured.size());
  assert(max_lag >= 0);
  const std::size_t segments = measured.size();
  const Eigen::Index n_inputs = segments > 0 ? inputs[0].cols() : 0;

  // Residual per segment (all rows; only evaluated ones are used), and the pooled means.
  std::vector<Eigen::VectorXd> r(segments);
  std::int64_t n = 0;
  double r_sum = 0.0;
  Eigen::VectorXd u_sum = Eigen::VectorXd::Zero(n_inputs);
  for (std::size_t s = 0; s < segments; ++s) {
    const Eigen::Index rows = measured[s].rows();
    r[s].resize(rows);
    for (Eigen::Index k = 0; k < rows; ++k) {
      r[s](k) = -sample_error(measured[s](k, channel), reported[s](k, channel), is_angle);
      if (evaluated[s](k)) {
        ++n;
        r_sum += r[s](k);
        // No inputs (an autonomous model): row(k) of an empty matrix offsets a null pointer.
        if (n_inputs > 0) u_sum += inputs[s].row(k).transpose();
      }
    }
  }
  ResidualTest test;
  test.samples = n;
  test.band = n > 0 ? kResidualBandZ / std::sqrt(static_cast<double>(n)) : kNaN;
  const double count = static_cast<double>(n);
  const double r_mean = n > 0 ? r_sum / count : 0.0;
  const Eigen::VectorXd u_mean = n > 0 ? Eigen::VectorXd(u_sum / count) : u_sum;

  // 1/N sum over in-segment pairs (t, t + tau), both evaluated, of a(t + tau) b(t), with the
  // pooled means removed. Direct sums: L is small (25) and segments are short enough.
  auto covariance = [&](int tau, auto&& a_at, auto&& b_at) {
    double sum = 0.0;
    for (std::size_t s = 0; s < segments; ++s) {
      const Eigen::Index rows = measured[s].rows();
      const Eigen::Index lo = std::max<Eigen::Index>(0, -tau);
      const Eigen::Index hi = std::min<Eigen::Index>(rows, rows - tau);
      for (Eigen::Index t = lo; t < hi; ++t) {
        if (evaluated[s](t) && evaluated[s](t + tau)) sum += a_at(s, t + tau) * b_at(s, t);
      }
    }
    return n > 0 ? sum / count : kNaN;
  };
  auto residual_at = [&](std::size_t s, Eigen::Index k) { return r[s](k) - r_mean; };

  const double r0 = covariance(0, residual_at, residual_at);
  auto finish = [&](Correlation& c, double scale, bool skip_zero) {
    c.outside = 0;
    for (std::size_t i = 0; i < c.lags.size(); ++i) {
      const auto at = static_cast<Eigen::Index>(i);
      c.values(at) = scale > 0.0 ? c.values(at) / scale : kNaN;
      if (skip_zero && c.lags[i] == 0) continue;
      if (std::isfinite(c.values(at)) && std::abs(c.values(at)) > test.band) ++c.outside;
    }
  };

  Correlation& ac = test.autocorrelation;
  ac.values.resize(max_lag + 1);
  for (int tau = 0; tau <= max_lag; ++tau) {
    ac.lags.push_back(tau);
    ac.values(tau) = covariance(tau, residual_at, residual_at);
  }
  finish(ac, r0, true);

  for (Eigen::Index j = 0; j < n_inputs; ++j) {
    auto input_at = [&](std::size_t s, Eigen::Index k) { return inputs[s](k, j) - u_mean(j); };
    const double u0 = covariance(0, input_at, input_at);
    Correlation c;
    c.values.resize(2 * max_lag + 1);
    for (int tau = -max_lag; tau <= max_lag; ++tau) {
      c.lags.push_back(tau);
      c.values(tau + max_lag) = covariance(tau, residual_at, input_at);
    }
    finish(c, std::sqrt(std::max(r0, 0.0) * std::max(u0, 0.0)), false);
    test.cross.push_back(std::move(c));
  }
  return test;
}

}  // namespace anemone::analysis
