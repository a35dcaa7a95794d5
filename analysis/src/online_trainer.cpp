#include "anemone/analysis/online_trainer.hpp"

#include <cassert>
#include <cmath>

#include "anemone/analysis/linear_init.hpp"
#include "anemone/schema/error.hpp"

namespace anemone::analysis {

std::string_view to_string(OnlineVariant variant) {
  return variant == OnlineVariant::Truncated ? "truncated" : "recursive";
}

OnlineVariant parse_online_variant(std::string_view text) {
  if (text == "truncated") return OnlineVariant::Truncated;
  if (text == "recursive") return OnlineVariant::Recursive;
  throw Error("unknown online variant '" + std::string(text) +
              "' (expected truncated or recursive)");
}

void OnlineOptions::validate() const {
  if (!(eta >= 0.0) || !std::isfinite(eta))
    throw Error("invalid online option: eta must be a finite number >= 0");
}

// Histories and sensitivities of one layer, structure of arrays across its n neurons. Index 0 of
// a history is the most recent past value (k-1) unless stated.
struct OnlineTrainer::LayerState {
  Matrix x;      // m x (Q+1) (n x (Q+1) when single_input): col q = x(k-q), col 0 current
  Matrix phi;    // n x (Q+1): col q = phi(k-q), col 0 current
  Vector ones;   // Q+1: entry q is 1 when phi(k-q) exists (k-q >= 0), the bias input history
  Matrix gamma;  // n x P: col p-1 = gamma(k-p)
  // Sensitivities of gamma; *_hist[p-1] is the value at k-p, *_now at k.
  std::vector<Matrix> sw_hist;  // n x m (n x 1 single_input)
  Matrix sc_hist;               // n x P
  std::vector<Matrix> sb_hist;  // n x (Q+1)
  std::vector<Matrix> sa_hist;  // n x P
  Matrix sw_now, sb_now, sa_now;
  Vector sc_now;
  // This step's values.
  Vector gamma_now, y, fprime, ebar, delta;
};

OnlineTrainer::OnlineTrainer(DynamicNetwork& network, OnlineOptions options)
    : network_(network), options_(options) {
  options_.validate();
  reset();
}

OnlineTrainer::~OnlineTrainer() = default;

void OnlineTrainer::reset() {
  layers_.clear();
  for (const Layer& L : network_.layers()) {
    const Index n = L.spec.neurons, P = L.spec.P, Q = L.spec.Q, m = L.W.cols();
    LayerState s;
    s.x = Matrix::Zero(L.spec.single_input ? n : L.inputs, Q + 1);
    s.phi = Matrix::Zero(n, Q + 1);
    s.ones = Vector::Zero(Q + 1);
    s.gamma = Matrix::Zero(n, P);
    s.sw_hist.assign(static_cast<std::size_t>(P), Matrix::Zero(n, m));
    s.sc_hist = Matrix::Zero(n, P);
    s.sb_hist.assign(static_cast<std::size_t>(P), Matrix::Zero(n, Q + 1));
    s.sa_hist.assign(static_cast<std::size_t>(P), Matrix::Zero(n, P));
    layers_.push_back(std::move(s));
  }
  output_sensitivities_ = Matrix::Zero(network_.outputs(), network_.parameter_count());
  steps_ = 0;
}

namespace {

// Shifts the columns of a history one place to the right (col q <- col q-1); col 0 is stale.
void shift_right(Matrix& h) {
  for (Index q = h.cols() - 1; q >= 1; --q) h.col(q) = h.col(q - 1);
}

template <typename T>
void push_front(std::vector<T>& hist, const T& value) {
  if (hist.empty()) return;
  for (std::size_t p = hist.size() - 1; p >= 1; --p) hist[p] = hist[p - 1];
  hist[0] = value;
}

}  // namespace

Vector OnlineTrainer::advance(const ConstVectorRef& input) {
  const bool recursive = options_.variant == OnlineVariant::Recursive;
  const std::vector<Layer>& layers = network_.layers();
  const std::size_t bypass = static_cast<std::size_t>(network_.bypass_begin());
  Vector x = input;
  for (std::size_t l = 0; l < layers.size(); ++l) {
    if (l == bypass) x = input;  // the bypass stack reads the inputs too
    const Layer& L = layers[l];
    LayerState& s = layers_[l];
    const Index P = L.spec.P, Q = L.spec.Q;
    shift_right(s.x);
    s.x.col(0) = x;
    shift_right(s.phi);
    if (L.spec.single_input) {
      s.phi.col(0) = L.W.col(0).cwiseProduct(x);
    } else {
      s.phi.col(0).noalias() = L.W * x;
    }
    if (L.spec.bias) s.phi.col(0) += L.c;
    // eq. (2)
    s.gamma_now = (L.B.array() * s.phi.array()).rowwise().sum().matrix();
    for (Index p = 1; p <= P; ++p) s.gamma_now -= L.A.col(p - 1).cwiseProduct(s.gamma.col(p - 1));

    // eq. (11): S_w_ji(k) = sum_q b_jq x_i(k-q) - sum_p a_jp S_w_ji(k-p)
    if (L.spec.single_input) {
      s.sw_now = (L.B.array() * s.x.array()).rowwise().sum().matrix();
    } else {
      s.sw_now.noalias() = L.B * s.x.transpose();
    }
    // The bias is a weight on an input that is 1 from the first sample on and 0 before it (the
    // zero initial state), so its eq. (11) sum runs over the q with k-q >= 0 only.
    for (Index q = Q; q >= 1; --q) s.ones[q] = s.ones[q - 1];
    s.ones[0] = 1.0;
    s.sc_now.noalias() = L.B * s.ones;
    for (Index p = 1; p <= P; ++p) {
      s.sw_now -= L.A.col(p - 1).asDiagonal() * s.sw_hist[static_cast<std::size_t>(p - 1)];
      s.sc_now -= L.A.col(p - 1).cwiseProduct(s.sc_hist.col(p - 1));
    }
    // eq. (13): S_b_q(k) = phi(k-q) [- sum_p a_p S_b_q(k-p)]
    s.sb_now = s.phi;
    // eq. (12): S_a_p(k) = -gamma(k-p) [- sum_j a_j S_a_p(k-j)]
    s.sa_now = -s.gamma;
    if (recursive) {
      for (Index p = 1; p <= P; ++p) {
        s.sb_now -= L.A.col(p - 1).asDiagonal() * s.sb_hist[static_cast<std::size_t>(p - 1)];
        s.sa_now -= L.A.col(p - 1).asDiagonal() * s.sa_hist[static_cast<std::size_t>(p - 1)];
      }
    }
    // eq. (3)
    const Vector z = L.g.cwiseProduct(s.gamma_now);
    if (L.spec.activation == Activation::Tanh) {
      s.y = z.array().tanh().matrix();
      s.fprime = (1.0 - s.y.array().square()).matrix();
    } else {
      s.y = z;
      s.fprime = Vector::Ones(z.size());
    }
    // Advance the histories to time k.
    shift_right(s.gamma);
    if (P > 0) s.gamma.col(0) = s.gamma_now;
    push_front(s.sw_hist, s.sw_now);
    shift_right(s.sc_hist);
    if (P > 0) s.sc_hist.col(0) = s.sc_now;
    if (recursive) {
      push_front(s.sb_hist, s.sb_now);
      push_front(s.sa_hist, s.sa_now);
    }
    x = s.y;
  }

  // dy/dv of each output neuron w.r.t. its own parameters (eq. 14), theta coordinates.
  const std::size_t last = layers.size() - 1;
  const Layer& L = layers[last];
  const LayerState& s = layers_[last];
  const auto& o = network_.offsets(static_cast<int>(last));
  const Index n = L.spec.neurons, P = L.spec.P;
  output_sensitivities_.setZero();
  for (Index j = 0; j < n; ++j) {
    const double fg = s.fprime[j] * L.g[j];
    for (Index i = 0; i < L.W.cols(); ++i)
      output_sensitivities_(j, o.W + j + n * i) = fg * s.sw_now(j, i);
    if (L.spec.bias) output_sensitivities_(j, o.c + j) = fg * s.sc_now[j];
    for (Index q = 0; q < L.B.cols(); ++q)
      output_sensitivities_(j, o.B + j + n * q) = fg * s.sb_now(j, q);
    if (P > 0) {
      const auto jac = L.A_jacobian.row(j).reshaped(P, P);
      const Vector st = jac.transpose() * s.sa_now.row(j).transpose();
      for (Index p = 0; p < P; ++p) output_sensitivities_(j, o.theta + j + n * p) = fg * st[p];
    }
    output_sensitivities_(j, o.g + j) = s.fprime[j] * s.gamma_now[j];
  }
  ++steps_;
  // With a bypass the network's output is the sum of both stacks' outputs (output_sensitivities_
  // holds the bypass's last layer's, as the header says of the last layer).
  if (network_.has_bypass()) return layers_[bypass - 1].y + s.y;
  return s.y;
}

void OnlineTrainer::adapt(const ConstVectorRef& measured) {
  std::vector<Layer>& layers = network_.mutable_layers();
  const Index nl = static_cast<Index>(layers.size());
  // Backward pass of deltas through the instantaneous b0 path (eqs. 19-20), all with the
  // parameters of step k.
  // With a bypass both stacks' output layers see the error of the summed output.
  const Index bypass = network_.bypass_begin();
  Vector output = layers_[static_cast<std::size_t>(bypass - 1)].y;
  if (network_.has_bypass()) output += layers_.back().y;
  layers_.back().ebar = measured - output;
  layers_[static_cast<std::size_t>(bypass - 1)].ebar = layers_.back().ebar;
  for (Index l = nl - 1; l >= 0; --l) {
    const Layer& L = layers[static_cast<std::size_t>(l)];
    LayerState& s = layers_[static_cast<std::size_t>(l)];
    s.delta = s.ebar.cwiseProduct(s.fprime).cwiseProduct(L.g);
    if (l > 0 && l != bypass) {  // a stack's first layer reads the inputs
      const Vector db0 = s.delta.cwiseProduct(L.B.col(0));
      LayerState& prev = layers_[static_cast<std::size_t>(l - 1)];
      if (L.spec.single_input) {
        prev.ebar = L.W.col(0).cwiseProduct(db0);
      } else {
        prev.ebar.noalias() = L.W.transpose() * db0;
      }
    }
  }
  // Updates v += eta delta S_v (eq. 10), computed first so that a non-finite one is skipped whole.
  const double eta = options_.eta;
  std::vector<Layer> updated = layers;
  // The linear start's bypass (--init linear) is held, as in batch training: its poles sit next
  // to the unit circle, where per-sample steps of every coefficient make it drift.
  const Index adapted = has_linear_bypass(network_.spec()) ? bypass : nl;
  for (Index l = 0; l < adapted; ++l) {
    Layer& U = updated[static_cast<std::size_t>(l)];
    const LayerState& s = layers_[static_cast<std::size_t>(l)];
    const Index P = U.spec.P;
    U.W += eta * (s.delta.asDiagonal() * s.sw_now);
    if (U.spec.bias) U.c += eta * s.delta.cwiseProduct(s.sc_now);
    U.B += eta * (s.delta.asDiagonal() * s.sb_now);
    if (P > 0) {
      for (Index j = 0; j < U.spec.neurons; ++j) {
        // U is a copy of the current layer, so its cached Jacobian is the one at theta(k).
        const auto jac = U.A_jacobian.row(j).reshaped(P, P);
        U.theta.row(j) +=
            eta * s.delta[j] * (jac.transpose() * s.sa_now.row(j).transpose()).transpose();
      }
    }
    U.g += eta * s.ebar.cwiseProduct(s.fprime).cwiseProduct(s.gamma_now);
  }
  bool finite = true;
  for (const Layer& U : updated) {
    finite = finite && U.W.allFinite() && U.c.allFinite() && U.B.allFinite() &&
             U.theta.allFinite() && U.g.allFinite();
  }
  if (!finite) {
    ++skipped_;
    return;
  }
  layers = std::move(updated);
  network_.update_denominators();
}

Vector OnlineTrainer::predict(const ConstVectorRef& input) {
  assert(input.size() == network_.inputs());
  return advance(input);
}

Vector OnlineTrainer::step(const ConstVectorRef& input, const ConstVectorRef& measured) {
  assert(input.size() == network_.inputs() && measured.size() == network_.outputs());
  Vector y = advance(input);
  if (measured.allFinite() && y.allFinite()) {
    if (options_.eta > 0.0) adapt(measured);
  } else {
    ++skipped_;
  }
  return y;
}

Matrix OnlineTrainer::run(const ConstMatrixRef& inputs, const ConstMatrixRef& measured) {
  Matrix out(inputs.rows(), network_.outputs());
  for (Index k = 0; k < inputs.rows(); ++k) {
    out.row(k) = step(inputs.row(k).transpose(), measured.row(k).transpose()).transpose();
  }
  return out;
}

}  // namespace anemone::analysis
