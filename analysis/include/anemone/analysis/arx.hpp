#pragma once
// Linear ARX baseline: least squares on the training segments, orders chosen by AIC, simulated
// in free run on test segments (the evaluation protocol then anchors it like any model).
//
// Model of output channel c (one MISO equation per output, the output's own past only):
//   y(k) = - sum_{i=1..na} a_i y(k-i) + sum_{j=1..m} sum_{i=nk..nk+nb-1} b_{j,i} u_j(k-i) + c
// with m input channels. Every input uses the same nb and nk; each output has its own orders.
// Values are in physical units (no normalization; the least-squares columns are scaled
// internally). Angle outputs are used as given: the dataset's heading is unwrapped, so the ARX
// model works on the continuous heading and only the metrics wrap its errors.
//
// Estimation: the regression rows are the samples k of each training segment with all of
// y(k-na).., u(k-nk-nb+1).. inside the same segment; no row ever uses samples of two segments.
// The pooled rows are solved by a rank-revealing QR (complete orthogonal decomposition), so a
// constant or collinear input gives the minimum-norm solution instead of a failure.
//
// Order selection (MATLAB `selstruc` style):
//   V   = 1/N sum_k (y(k) - phi(k)^T theta)^2     (one-step residual on the training rows)
//   AIC = log V + 2 d / N,  d = na + m nb + 1 (the +1 is the constant c)
// over the grid na in [na_min, na_max], nb in [nb_min, nb_max], nk in `delays`. Every candidate
// is fitted on the same rows (those valid for the largest orders of the grid), so that V and N
// are comparable. Ties keep the candidate met first in the order na, then nb, then nk, all
// ascending.
//
// Stability (an unstable ARX model diverges in free run; closed-loop, integrating vehicle data
// such as heading from yaw torque give least-squares poles just outside the unit circle): with
// `stabilize` (default), a fit whose A polynomial z^na + a_1 z^(na-1) + ... + a_na has a root
// with |z| >= 1 gets those roots mirrored into the circle (z -> z / |z|^2, radius at most
// 1 - 1e-6; MATLAB `polystab`), then b and c refitted by least squares with A fixed; V and AIC
// are those of the stabilized model. Without it, unstable candidates are chosen only when no
// stable one exists.
//
// Free-run simulation: the first n0 = max(na, nk + nb - 1) simulated values of a segment are the
// measured ones (initial conditions); from k = n0 on, the model uses its own past outputs, never
// measured ones, and the segment's inputs.
//
// Errors: fit_arx throws anemone::Error when no training row exists (segments too short for the
// grid) or options are invalid. Threading: pure functions.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace anemone::analysis {

struct ArxOrders {
  int na = 1;  // output lags, >= 0
  int nb = 1;  // input taps per input, >= 1
  int nk = 1;  // input delay in samples, >= 0
  friend bool operator==(const ArxOrders&, const ArxOrders&) = default;
};

struct ArxOptions {
  int na_min = 1;
  int na_max = 4;
  int nb_min = 1;
  int nb_max = 4;
  std::vector<int> delays = {0, 1};
  bool stabilize = true;  // mirror poles with |z| >= 1 into the unit circle (see above)
  // Throws anemone::Error naming the wrong field (min > max, negative, empty delays).
  void validate() const;
};

// One output's fitted equation.
struct ArxChannel {
  ArxOrders orders;
  Eigen::VectorXd a;  // na coefficients a_1..a_na
  Eigen::MatrixXd b;  // inputs x nb; b(j, i) multiplies u_j(k - nk - i)
  double c = 0.0;     // constant term
  double loss = 0.0;  // V on the training rows
  double aic = 0.0;
  std::int64_t rows = 0;    // N, training rows used
  double max_pole = 0.0;    // largest |root| of the A polynomial (0 when na = 0)
  bool stabilized = false;  // its roots were mirrored into the unit circle
};

// One AIC candidate, kept for reports and tests.
struct ArxCandidate {
  ArxOrders orders;
  double loss = 0.0;
  double aic = 0.0;
  double max_pole = 0.0;
  bool stabilized = false;
};

struct ArxModel {
  int inputs = 0;                                     // m, columns of the input matrices
  std::vector<ArxChannel> channels;                   // one per output column
  std::vector<std::vector<ArxCandidate>> candidates;  // per output: the AIC grid (may be empty)
};

// Fits output column `channel` with fixed orders, using rows k >= max(first_row, n0) of each
// segment (n0 as above), stabilized as above when `stabilize`. inputs[s]: samples x m;
// outputs[s]: samples x outputs.
ArxChannel fit_arx_channel(const std::vector<Eigen::MatrixXd>& inputs,
                           const std::vector<Eigen::MatrixXd>& outputs, Eigen::Index channel,
                           const ArxOrders& orders, Eigen::Index first_row = 0,
                           bool stabilize = true);

// Fits every output column with its orders chosen by AIC over options' grid.
ArxModel fit_arx(const std::vector<Eigen::MatrixXd>& inputs,
                 const std::vector<Eigen::MatrixXd>& outputs, const ArxOptions& options = {});

// Fits every output column with the given orders (one per column, or one for all), stabilized.
ArxModel fit_arx(const std::vector<Eigen::MatrixXd>& inputs,
                 const std::vector<Eigen::MatrixXd>& outputs, const std::vector<ArxOrders>& orders);

// Largest root modulus of z^na + a_1 z^(na-1) + ... + a_na (0 for an empty a).
double max_pole_modulus(const Eigen::VectorXd& a);

// Free-run simulation over one segment: inputs samples x m, measured samples x outputs (only its
// first n0 rows per channel are read, as initial conditions). Returns samples x outputs.
Eigen::MatrixXd simulate_arx(const ArxModel& model, const Eigen::MatrixXd& inputs,
                             const Eigen::MatrixXd& measured);

// The k-step predictor over one segment: in every window [k0, k0 + h) of make_windows() the
// recursion starts from the measured outputs up to k0 (y_rep(k0) = y(k0)) and runs on its own
// predictions after it; the first history samples are the measured values, as in
// simulate_arx(). h <= 0: simulate_arx().
Eigen::MatrixXd predict_arx_windows(const ArxModel& model, const Eigen::MatrixXd& inputs,
                                    const Eigen::MatrixXd& measured, std::int64_t h);

// "na=2 nb=1 nk=1" for logs and reports.
std::string describe(const ArxOrders& orders);

}  // namespace anemone::analysis
