// ARX least squares, AIC order selection and free-run simulation (contract in arx.hpp).

#include "anemone/analysis/arx.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <complex>
#include <limits>

#include "anemone/schema/error.hpp"

namespace anemone::analysis {
namespace {

// Samples of history an equation needs before its first row.
Eigen::Index history(const ArxOrders& o) { return std::max<Eigen::Index>(o.na, o.nk + o.nb - 1); }

Eigen::Index parameter_count(const ArxOrders& o, Eigen::Index inputs) {
  return o.na + inputs * o.nb + 1;
}

// Regressor of sample k: [-y(k-1) .. -y(k-na), u_1(k-nk) .. u_1(k-nk-nb+1), .., u_m(..), 1].
// `y` is the output column (measured for estimation, simulated in free run).
template <typename OutputColumn>
void regressor(const OutputColumn& y, const Eigen::MatrixXd& u, Eigen::Index k, const ArxOrders& o,
               double* phi) {
  Eigen::Index at = 0;
  for (int i = 1; i <= o.na; ++i) phi[at++] = -y(k - i);
  for (Eigen::Index j = 0; j < u.cols(); ++j) {
    for (int i = 0; i < o.nb; ++i) phi[at++] = u(k - o.nk - i, j);
  }
  phi[at] = 1.0;
}

// Least squares by a complete orthogonal decomposition (minimum-norm when rank deficient).
// Column scaling keeps the rank decision independent of the channels' units.
Eigen::VectorXd least_squares(const Eigen::MatrixXd& phi, const Eigen::VectorXd& target) {
  Eigen::VectorXd scale = phi.colwise().norm().transpose();
  for (Eigen::Index j = 0; j < scale.size(); ++j) {
    if (!(scale(j) > 0.0)) scale(j) = 1.0;
  }
  const Eigen::MatrixXd scaled = phi * scale.cwiseInverse().asDiagonal();
  return Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>(scaled)
      .solve(target)
      .cwiseQuotient(scale);
}

Eigen::VectorXcd poles(const Eigen::VectorXd& a) {
  const Eigen::Index na = a.size();
  // Companion matrix of z^na + a_1 z^(na-1) + ... + a_na: its eigenvalues are the poles.
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(na, na);
  companion.row(0) = -a.transpose();
  for (Eigen::Index i = 1; i < na; ++i) companion(i, i - 1) = 1.0;
  return companion.eigenvalues();
}

// a of the monic polynomial whose roots are those of `a`, with every root r of |r| >= 1 replaced
// by its mirror image r / |r|^2 (at most kMaxStabilizedRadius from the origin). Conjugate pairs
// stay pairs, so the coefficients are real up to rounding.
Eigen::VectorXd stabilized_polynomial(const Eigen::VectorXd& a) {
  constexpr double kMaxStabilizedRadius = 1.0 - 1e-6;
  Eigen::VectorXcd roots = poles(a);
  for (Eigen::Index i = 0; i < roots.size(); ++i) {
    const double radius = std::abs(roots(i));
    if (radius >= 1.0) {
      roots(i) = std::polar(std::min(1.0 / radius, kMaxStabilizedRadius), std::arg(roots(i)));
    }
  }
  // prod (z - r_i) = z^na + c_1 z^(na-1) + ... + c_na.
  Eigen::VectorXcd c = Eigen::VectorXcd::Zero(roots.size() + 1);
  c(0) = 1.0;
  for (Eigen::Index i = 0; i < roots.size(); ++i) {
    for (Eigen::Index j = i + 1; j >= 1; --j) c(j) -= roots(i) * c(j - 1);
  }
  return c.tail(roots.size()).real();
}

void check_shapes(const std::vector<Eigen::MatrixXd>& inputs,
                  const std::vector<Eigen::MatrixXd>& outputs) {
  if (inputs.size() != outputs.size()) {
    throw Error("ARX: " + std::to_string(inputs.size()) + " input segments but " +
                std::to_string(outputs.size()) + " output segments");
  }
  for (std::size_t s = 0; s < inputs.size(); ++s) {
    if (inputs[s].rows() != outputs[s].rows() || inputs[s].cols() != inputs[0].cols() ||
        outputs[s].cols() != outputs[0].cols()) {
      throw Error("ARX: segment " + std::to_string(s) + " has inconsistent shapes (inputs " +
                  std::to_string(inputs[s].rows()) + "x" + std::to_string(inputs[s].cols()) +
                  ", outputs " + std::to_string(outputs[s].rows()) + "x" +
                  std::to_string(outputs[s].cols()) + ")");
    }
  }
}

}  // namespace

void ArxOptions::validate() const {
  auto fail = [](const std::string& what) { throw Error("ARX options: " + what); };
  if (na_min < 0) fail("na_min must be >= 0, got " + std::to_string(na_min));
  if (na_max < na_min) fail("na_max must be >= na_min");
  if (nb_min < 1) fail("nb_min must be >= 1, got " + std::to_string(nb_min));
  if (nb_max < nb_min) fail("nb_max must be >= nb_min");
  if (delays.empty()) fail("at least one delay nk is needed");
  for (int nk : delays) {
    if (nk < 0) fail("delay nk must be >= 0, got " + std::to_string(nk));
  }
}

std::string describe(const ArxOrders& o) {
  return "na=" + std::to_string(o.na) + " nb=" + std::to_string(o.nb) +
         " nk=" + std::to_string(o.nk);
}

double max_pole_modulus(const Eigen::VectorXd& a) {
  const Eigen::Index na = a.size();
  if (na == 0) return 0.0;
  return poles(a).cwiseAbs().maxCoeff();
}

ArxChannel fit_arx_channel(const std::vector<Eigen::MatrixXd>& inputs,
                           const std::vector<Eigen::MatrixXd>& outputs, Eigen::Index channel,
                           const ArxOrders& orders, Eigen::Index first_row, bool stabilize) {
  check_shapes(inputs, outputs);
  assert(orders.na >= 0 && orders.nb >= 1 && orders.nk >= 0);
  const Eigen::Index m = inputs.empty() ? 0 : inputs[0].cols();
  const Eigen::Index d = parameter_count(orders, m);
  const Eigen::Index start = std::max(first_row, history(orders));

  Eigen::Index rows = 0;
  for (const Eigen::MatrixXd& y : outputs) rows += std::max<Eigen::Index>(0, y.rows() - start);
  if (rows < d) {
    throw Error("ARX " + describe(orders) + ": " + std::to_string(rows) + " training rows for " +
                std::to_string(d) + " parameters (training segments too short)");
  }
  // Rows of the regression never mix segments: each segment contributes k = start..n-1.
  Eigen::MatrixXd phi(rows, d);
  Eigen::VectorXd target(rows);
  Eigen::Index at = 0;
  Eigen::VectorXd row(d);
  for (std::size_t s = 0; s < outputs.size(); ++s) {
    const auto y = outputs[s].col(channel);
    for (Eigen::Index k = start; k < y.size(); ++k) {
      regressor(y, inputs[s], k, orders, row.data());
      phi.row(at) = row.transpose();
      target(at) = y(k);
      ++at;
    }
  }
  Eigen::VectorXd theta = least_squares(phi, target);
  bool stabilized = false;
  if (stabilize && orders.na > 0 && max_pole_modulus(theta.head(orders.na)) >= 1.0) {
    // MATLAB polystab: mirror the offending roots into the unit circle, then refit the input
    // and constant terms with A fixed: y(k) + sum a_i y(k-i) = phi_u(k)^T theta_u.
    theta.head(orders.na) = stabilized_polynomial(theta.head(orders.na));
    const Eigen::VectorXd filtered = target - phi.leftCols(orders.na) * theta.head(orders.na);
    theta.tail(d - orders.na) = least_squares(phi.rightCols(d - orders.na), filtered);
    stabilized = true;
  }

  ArxChannel out;
  out.orders = orders;
  out.a = theta.head(orders.na);
  out.b.resize(m, orders.nb);
  for (Eigen::Index j = 0; j < m; ++j) {
    out.b.row(j) = theta.segment(orders.na + j * orders.nb, orders.nb).transpose();
  }
  out.c = theta(d - 1);
  out.rows = rows;
  const double n = static_cast<double>(rows);
  out.loss = (target - phi * theta).squaredNorm() / n;
  out.aic = std::log(out.loss) + 2.0 * static_cast<double>(d) / n;
  out.max_pole = max_pole_modulus(out.a);
  out.stabilized = stabilized;
  return out;
}

ArxModel fit_arx(const std::vector<Eigen::MatrixXd>& inputs,
                 const std::vector<Eigen::MatrixXd>& outputs, const ArxOptions& options) {
  options.validate();
  check_shapes(inputs, outputs);
  if (outputs.empty()) throw Error("ARX: no training segment");
  ArxModel model;
  model.inputs = static_cast<int>(inputs[0].cols());
  // The rows valid for the largest orders of the grid, shared by every candidate.
  const int max_delay = *std::max_element(options.delays.begin(), options.delays.end());
  const Eigen::Index common_start = history(ArxOrders{options.na_max, options.nb_max, max_delay});

  for (Eigen::Index c = 0; c < outputs[0].cols(); ++c) {
    std::vector<ArxCandidate> candidates;
    ArxChannel best_any, best_stable;
    bool have_any = false, have_stable = false;
    for (int na = options.na_min; na <= options.na_max; ++na) {
      for (int nb = options.nb_min; nb <= options.nb_max; ++nb) {
        for (int nk : options.delays) {
          ArxChannel fit =
              fit_arx_channel(inputs, outputs, c, {na, nb, nk}, common_start, options.stabilize);
          candidates.push_back({fit.orders, fit.loss, fit.aic, fit.max_pole, fit.stabilized});
          // Strict < keeps the first candidate on ties (log 0 = -inf for exact data included).
          if (!have_any || fit.aic < best_any.aic) {
            best_any = fit;
            have_any = true;
          }
          if (fit.max_pole < 1.0 && (!have_stable || fit.aic < best_stable.aic)) {
            best_stable = fit;
            have_stable = true;
          }
        }
      }
    }
    // After stabilization every candidate is stable; without it, an unstable model is kept only
    // when no stable candidate exists.
    model.channels.push_back(have_stable ? best_stable : best_any);
    model.candidates.push_back(std::move(candidates));
  }
  return model;
}

ArxModel fit_arx(const std::vector<Eigen::MatrixXd>& inputs,
                 const std::vector<Eigen::MatrixXd>& outputs,
                 const std::vector<ArxOrders>& orders) {
  check_shapes(inputs, outputs);
  if (outputs.empty()) throw Error("ARX: no training segment");
  const auto n_out = static_cast<std::size_t>(outputs[0].cols());
  if (orders.size() != 1 && orders.size() != n_out) {
    throw Error("ARX: " + std::to_string(orders.size()) + " order sets for " +
                std::to_string(n_out) + " outputs");
  }
  ArxModel model;
  model.inputs = static_cast<int>(inputs[0].cols());
  for (std::size_t c = 0; c < n_out; ++c) {
    const ArxOrders& o = orders.size() == 1 ? orders[0] : orders[c];
    if (o.na < 0 || o.nb < 1 || o.nk < 0) throw Error("ARX: invalid orders " + describe(o));
    model.channels.push_back(fit_arx_channel(inputs, outputs, static_cast<Eigen::Index>(c), o));
    model.candidates.emplace_back();
  }
  return model;
}

namespace {

// A channel's coefficients in regressor() order: a, then b per input, then c.
Eigen::VectorXd coefficients(const ArxChannel& ch, Eigen::Index inputs) {
  Eigen::VectorXd theta(parameter_count(ch.orders, inputs));
  theta.head(ch.orders.na) = ch.a;
  for (Eigen::Index j = 0; j < inputs; ++j) {
    theta.segment(ch.orders.na + j * ch.orders.nb, ch.orders.nb) = ch.b.row(j).transpose();
  }
  theta(theta.size() - 1) = ch.c;
  return theta;
}

}  // namespace

Eigen::MatrixXd simulate_arx(const ArxModel& model, const Eigen::MatrixXd& inputs,
                             const Eigen::MatrixXd& measured) {
  assert(inputs.rows() == measured.rows());
  assert(inputs.cols() == model.inputs);
  assert(measured.cols() == static_cast<Eigen::Index>(model.channels.size()));
  const Eigen::Index n = measured.rows();
  Eigen::MatrixXd y(n, measured.cols());
  for (Eigen::Index c = 0; c < measured.cols(); ++c) {
    const ArxChannel& ch = model.channels[static_cast<std::size_t>(c)];
    const Eigen::Index n0 = std::min(n, history(ch.orders));
    y.col(c).head(n0) = measured.col(c).head(n0);  // initial conditions: measured values
    const Eigen::VectorXd theta = coefficients(ch, inputs.cols());
    Eigen::VectorXd phi(theta.size());
    auto sim = y.col(c);
    for (Eigen::Index k = n0; k < n; ++k) {
      regressor(sim, inputs, k, ch.orders, phi.data());  // own past outputs only
      sim(k) = phi.dot(theta);
    }
  }
  return y;
}

Eigen::MatrixXd predict_arx_windows(const ArxModel& model, const Eigen::MatrixXd& inputs,
                                    const Eigen::MatrixXd& measured, std::int64_t h) {
  if (h <= 0) return simulate_arx(model, inputs, measured);
  const Eigen::Index n = measured.rows();
  Eigen::MatrixXd y(n, measured.cols());
  for (Eigen::Index c = 0; c < measured.cols(); ++c) {
    const ArxChannel& ch = model.channels[static_cast<std::size_t>(c)];
    const Eigen::Index n0 = std::min(n, history(ch.orders));
    const Eigen::VectorXd theta = coefficients(ch, inputs.cols());
    Eigen::VectorXd phi(theta.size());
    Eigen::VectorXd sim = measured.col(c);  // the measured past; each window overwrites its own
    for (Eigen::Index k0 = 0; k0 < n; k0 += h) {
      const Eigen::Index end = std::min<Eigen::Index>(n, k0 + h);
      // The window's past is measured: restore what the previous window predicted over it.
      const Eigen::Index previous = std::max<Eigen::Index>(0, k0 - h);
      sim.segment(previous, k0 - previous) = measured.col(c).segment(previous, k0 - previous);
      y(k0, c) = measured(k0, c);
      for (Eigen::Index k = k0 + 1; k < end; ++k) {
        if (k < n0) {
          y(k, c) = measured(k, c);  // initial conditions, as simulate_arx
          continue;
        }
        regressor(sim, inputs, k, ch.orders, phi.data());
        sim(k) = phi.dot(theta);
        y(k, c) = sim(k);
      }
    }
  }
  return y;
}

}  // namespace anemone::analysis
