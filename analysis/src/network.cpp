#include "anemone/analysis/network.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>

#include "simd/layer_kernels.hpp"

#include "anemone/analysis/random.hpp"
#include "anemone/schema/error.hpp"

namespace anemone::analysis {

std::string_view to_string(Activation activation) {
  return activation == Activation::Tanh ? "tanh" : "identity";
}

Activation parse_activation(std::string_view text) {
  if (text == "tanh") return Activation::Tanh;
  if (text == "identity") return Activation::Identity;
  throw Error("unknown activation '" + std::string(text) + "' (expected tanh or identity)");
}

std::string_view to_string(InputLayer input_layer) {
  return input_layer == InputLayer::Pass ? "pass" : "dynamic";
}

InputLayer parse_input_layer(std::string_view text) {
  if (text == "pass") return InputLayer::Pass;
  if (text == "dynamic") return InputLayer::Dynamic;
  throw Error("unknown input layer '" + std::string(text) + "' (expected pass or dynamic)");
}

void NetworkSpec::validate() const {
  if (inputs < 1)
    throw Error("network needs at least one input (got " + std::to_string(inputs) + ")");
  if (layers.empty()) throw Error("network needs at least one layer (the output layer)");
  auto check = [&](const std::vector<LayerSpec>& stack, const std::string& prefix) {
    int m = inputs;
    for (std::size_t l = 0; l < stack.size(); ++l) {
      const LayerSpec& s = stack[l];
      const std::string where = prefix + "layer " + std::to_string(l) + ": ";
      if (s.neurons < 1) throw Error(where + "needs at least one neuron");
      if (s.P < 0 || s.Q < 0 || s.P > kMaxFilterOrder || s.Q > kMaxFilterOrder) {
        throw Error(where + "orders must be from 0 to " + std::to_string(kMaxFilterOrder) +
                    " (got P=" + std::to_string(s.P) + ", Q=" + std::to_string(s.Q) + ")");
      }
      if (s.single_input && s.neurons != m) {
        throw Error(where + "a single-input layer needs one neuron per input (" +
                    std::to_string(m) + "), got " + std::to_string(s.neurons));
      }
      m = s.neurons;
    }
  };
  check(layers, "");
  check(bypass, "bypass ");
  if (!bypass.empty() && bypass.back().neurons != outputs()) {
    throw Error("the bypass's last layer has " + std::to_string(bypass.back().neurons) +
                " neuron(s); it needs one per output (" + std::to_string(outputs()) + ")");
  }
}

NetworkSpec make_network_spec(const ArchitectureOptions& o) {
  NetworkSpec spec;
  spec.inputs = o.inputs;
  if (o.input_layer == InputLayer::Dynamic) {
    spec.layers.push_back(LayerSpec{o.inputs, o.P, o.Q, Activation::Tanh, o.bias, true});
  }
  for (int n : o.hidden)
    spec.layers.push_back(LayerSpec{n, o.P, o.Q, Activation::Tanh, o.bias, false});
  spec.layers.push_back(LayerSpec{o.outputs, o.P, o.Q, o.output_activation, o.bias, false});
  spec.validate();
  return spec;
}

// ---------------------------------------------------------------------------------------------
// Reflection coefficients <-> denominator.

void theta_to_a(const ConstVectorRef& theta, VectorRef a, Matrix* jacobian) {
  const Index P = theta.size();
  assert(a.size() == P);
  Vector k(P), dk(P);
  for (Index p = 0; p < P; ++p) {
    // tanh rounds to +-1 for |theta| > ~19, where 1 - k^2 = 0 is the derivative of the rounded
    // map; the radius scaling below keeps the poles inside even then.
    k[p] = std::tanh(theta[p]);
    dk[p] = 1.0 - k[p] * k[p];
  }
  // Step-up recursion, order m = 1..P: a^(m)_i = a^(m-1)_i + k_m a^(m-1)_{m-i}, a^(m)_m = k_m.
  // D holds da^(m)/dk (forward mode; P is small).
  Vector cur = Vector::Zero(P), prev(P);
  Matrix D, Dprev;
  if (jacobian) D = Matrix::Zero(P, P);
  for (Index m = 1; m <= P; ++m) {
    prev = cur;
    if (jacobian) Dprev = D;
    const double km = k[m - 1];
    for (Index i = 1; i < m; ++i) {
      cur[i - 1] = prev[i - 1] + km * prev[m - i - 1];
      if (jacobian) {
        D.row(i - 1) = Dprev.row(i - 1) + km * Dprev.row(m - i - 1);
        D(i - 1, m - 1) += prev[m - i - 1];
      }
    }
    cur[m - 1] = km;
    if (jacobian) {
      D.row(m - 1).setZero();
      D(m - 1, m - 1) = 1.0;
    }
  }
  // a_p = rho^p a^_p: A(z / rho) has the roots of A scaled by rho.
  double scale = 1.0;
  for (Index p = 0; p < P; ++p) {
    scale *= kPoleRadius;
    a[p] = scale * cur[p];
    if (jacobian) D.row(p) *= scale;
  }
  if (jacobian) *jacobian = D * dk.asDiagonal();
}

bool a_to_theta(const ConstVectorRef& a, VectorRef theta) {
  const Index P = a.size();
  assert(theta.size() == P);
  Vector cur(P), k(P);
  double scale = 1.0;
  for (Index p = 0; p < P; ++p) {
    scale *= kPoleRadius;
    cur[p] = a[p] / scale;
  }
  // Step-down recursion: k_m = a^(m)_m, a^(m-1)_i = (a^(m)_i - k_m a^(m)_{m-i}) / (1 - k_m^2).
  for (Index m = P; m >= 1; --m) {
    const double km = cur[m - 1];
    if (!(std::abs(km) < 1.0)) return false;  // also rejects NaN
    k[m - 1] = km;
    Vector next(m - 1);
    for (Index i = 1; i < m; ++i)
      next[i - 1] = (cur[i - 1] - km * cur[m - i - 1]) / (1.0 - km * km);
    cur.head(m - 1) = next;
  }
  for (Index p = 0; p < P; ++p) theta[p] = std::atanh(k[p]);
  return true;
}

std::vector<std::complex<double>> polynomial_roots(const ConstVectorRef& a) {
  const Index P = a.size();
  std::vector<std::complex<double>> roots;
  if (P == 0) return roots;
  // Companion matrix of z^P + a_1 z^(P-1) + ... + a_P: first row -a, ones on the subdiagonal.
  Matrix C = Matrix::Zero(P, P);
  C.row(0) = -a.transpose();
  for (Index i = 1; i < P; ++i) C(i, i - 1) = 1.0;
  Eigen::EigenSolver<Matrix> solver(C, false);
  const auto& values = solver.eigenvalues();
  for (Index i = 0; i < P; ++i) roots.push_back(values[i]);
  return roots;
}

// ---------------------------------------------------------------------------------------------
// DynamicNetwork.

Index NetworkSpec::parameter_count() const {
  constexpr Index kMax = std::numeric_limits<Index>::max();
  Index count = 0;
  auto add = [&](Index n) { count = n > kMax - count ? kMax : count + n; };
  for (const auto* stack : {&layers, &bypass}) {
    Index m = inputs;  // the bypass reads the inputs too
    for (const LayerSpec& s : *stack) {
      const Index n = s.neurons;
      add(n * (s.single_input ? 1 : m));  // W (n, m < 2^31: no overflow)
      if (s.bias) add(n);                 // c
      add(n * (Index{s.Q} + 1));          // B
      add(n * s.P);                       // theta
      add(n);                             // g
      m = n;
    }
  }
  return count;
}

DynamicNetwork::DynamicNetwork(NetworkSpec spec) : spec_(std::move(spec)) {
  spec_.validate();
  std::vector<LayerSpec> all = spec_.layers;
  all.insert(all.end(), spec_.bypass.begin(), spec_.bypass.end());
  int m = spec_.inputs;
  Index offset = 0;
  for (std::size_t l = 0; l < all.size(); ++l) {
    const LayerSpec& s = all[l];
    if (static_cast<int>(l) == bypass_begin()) m = spec_.inputs;  // the bypass reads the inputs
    Layer L;
    L.spec = s;
    L.inputs = m;
    const Index n = s.neurons;
    L.W = Matrix::Zero(n, s.single_input ? 1 : m);
    L.c = Vector::Zero(n);
    L.B = Matrix::Zero(n, s.Q + 1);
    L.B.col(0).setOnes();
    L.theta = Matrix::Zero(n, s.P);
    L.A = Matrix::Zero(n, s.P);
    L.A_jacobian = Matrix::Zero(n, Index{s.P} * s.P);
    L.g = Vector::Ones(n);
    Offsets o;
    o.W = offset;
    offset += L.W.size();
    o.c = offset;
    if (s.bias) offset += n;
    o.B = offset;
    offset += L.B.size();
    o.theta = offset;
    offset += L.theta.size();
    o.g = offset;
    offset += n;
    o.end = offset;
    layers_.push_back(std::move(L));
    offsets_.push_back(o);
    m = s.neurons;
  }
  parameter_count_ = offset;
  assert(parameter_count_ == spec_.parameter_count());
  update_denominators();
}

Vector DynamicNetwork::parameters() const {
  Vector v(parameter_count_);
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const Layer& L = layers_[l];
    const Offsets& o = offsets_[l];
    v.segment(o.W, L.W.size()) = L.W.reshaped();
    if (L.spec.bias) v.segment(o.c, L.c.size()) = L.c;
    v.segment(o.B, L.B.size()) = L.B.reshaped();
    v.segment(o.theta, L.theta.size()) = L.theta.reshaped();
    v.segment(o.g, L.g.size()) = L.g;
  }
  return v;
}

void DynamicNetwork::set_parameters(const ConstVectorRef& v) {
  if (v.size() != parameter_count_) {
    throw Error("parameter vector has " + std::to_string(v.size()) + " entries, the network " +
                std::to_string(parameter_count_));
  }
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    Layer& L = layers_[l];
    const Offsets& o = offsets_[l];
    L.W.reshaped() = v.segment(o.W, L.W.size());
    if (L.spec.bias) L.c = v.segment(o.c, L.c.size());
    L.B.reshaped() = v.segment(o.B, L.B.size());
    L.theta.reshaped() = v.segment(o.theta, L.theta.size());
    L.g = v.segment(o.g, L.g.size());
  }
  update_denominators();
}

namespace {

// A and da/dtheta of neuron j from its theta.
void derive_denominator(Layer& L, Index j) {
  const Index P = L.spec.P;
  // No feedback: nothing to derive (and row() of the empty theta would offset a null pointer,
  // which UBSan reports; found by fuzz/model_file_fuzz.cpp on a valid model file).
  if (P == 0) return;
  Vector a(P);
  Matrix jac;
  theta_to_a(L.theta.row(j).transpose(), a, &jac);
  L.A.row(j) = a.transpose();
  L.A_jacobian.row(j) = jac.reshaped().transpose();
}

}  // namespace

void DynamicNetwork::update_denominators() {
  for (Layer& L : layers_) {
    L.A_jacobian.resize(L.spec.neurons, Index{L.spec.P} * L.spec.P);
    for (Index j = 0; j < L.theta.rows(); ++j) derive_denominator(L, j);
  }
}

void DynamicNetwork::initialize(Random& random, const InitOptions& options) {
  // Draw order is part of the seed's meaning: layer by layer, W, B, theta (column-major), so a
  // change here changes every seeded model; keep it stable.
  for (Layer& L : layers_) {
    const Index n = L.spec.neurons;
    const Index m = L.W.cols();
    // Glorot-uniform weights keep tanh layers out of saturation at the start; a single-input
    // neuron has fan-in 1 and fan-out 1.
    const double fan_in = L.spec.single_input ? 1.0 : static_cast<double>(L.inputs);
    const double limit = std::sqrt(6.0 / (fan_in + static_cast<double>(n)));
    for (Index i = 0; i < m; ++i)
      for (Index j = 0; j < n; ++j) L.W(j, i) = random.uniform(-limit, limit);
    L.c.setZero();
    const double s = options.b_scale / std::sqrt(static_cast<double>(L.spec.Q + 1));
    for (Index q = 0; q < L.B.cols(); ++q)
      for (Index j = 0; j < n; ++j) L.B(j, q) = random.uniform(-s, s);
    for (Index p = 0; p < L.theta.cols(); ++p) {
      for (Index j = 0; j < n; ++j)
        L.theta(j, p) = random.uniform(-options.theta_range, options.theta_range);
    }
    L.g.setConstant(options.g);
  }
  update_denominators();
}

void DynamicNetwork::set_raw_a(int layer, const ConstMatrixRef& a) {
  Layer& L = layers_.at(layer);
  if (a.rows() != L.A.rows() || a.cols() != L.A.cols()) {
    throw Error("layer " + std::to_string(layer) + ": denominator must be " +
                std::to_string(L.A.rows()) + " x " + std::to_string(L.A.cols()));
  }
  Vector theta(L.spec.P);
  for (Index j = 0; j < a.rows(); ++j) {
    if (!a_to_theta(a.row(j).transpose(), theta)) {
      throw Error("layer " + std::to_string(layer) + ", neuron " + std::to_string(j) +
                  ": denominator has a pole with |z| >= " + std::to_string(kPoleRadius) +
                  " (outside the stable parametrization)");
    }
    L.theta.row(j) = theta.transpose();
  }
  for (Index j = 0; j < a.rows(); ++j) derive_denominator(L, j);
  // Keep a exactly as given rather than re-deriving it from theta: the round trip changes a by
  // rounding (~1e-16), which the dynamics of a pole near the unit circle amplify to ~1e-12 over a
  // few hundred steps (measured on the shared test vectors).
  L.A = a;
}

void DynamicNetwork::set_layer(int layer, const ConstMatrixRef& W, const ConstVectorRef& c,
                               const ConstMatrixRef& B, const ConstVectorRef& g) {
  Layer& L = layers_.at(layer);
  const std::string where = "layer " + std::to_string(layer) + ": ";
  if (W.rows() != L.W.rows() || W.cols() != L.W.cols()) {
    throw Error(where + "W must be " + std::to_string(L.W.rows()) + " x " +
                std::to_string(L.W.cols()));
  }
  if (c.size() != L.c.size()) throw Error(where + "bias must have one entry per neuron");
  if (B.rows() != L.B.rows() || B.cols() != L.B.cols()) {
    throw Error(where + "B must be " + std::to_string(L.B.rows()) + " x " +
                std::to_string(L.B.cols()));
  }
  if (g.size() != L.g.size()) throw Error(where + "g must have one entry per neuron");
  L.W = W;
  L.c = L.spec.bias ? Vector(c) : Vector::Zero(L.c.size());
  L.B = B;
  L.g = g;
}

std::vector<std::complex<double>> DynamicNetwork::poles(int layer, int neuron) const {
  return polynomial_roots(layers_.at(layer).A.row(neuron).transpose());
}

double DynamicNetwork::max_pole_modulus() const {
  double r = 0.0;
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    for (int j = 0; j < layers_[l].spec.neurons; ++j)
      for (const auto& z : poles(static_cast<int>(l), j)) r = std::max(r, std::abs(z));
  }
  return r;
}

NetworkState DynamicNetwork::zero_state() const {
  NetworkState state;
  for (const Layer& L : layers_) {
    state.layers.push_back(
        {Matrix::Zero(L.spec.neurons, L.spec.Q), Matrix::Zero(L.spec.neurons, L.spec.P)});
  }
  return state;
}

std::string_view kernel_build() {
#if defined(__aarch64__)
  // The generic build alone, which rounds unlike x86-64's (FMA contraction, Eigen's NEON FMA:
  // docs/RELIABILITY.md, "Portability"), so named apart: a sweep never mixes the two.
  return "generic-arm64";
#else
  return simd::use_avx512() ? "avx512" : "generic";
#endif
}

// ---------------------------------------------------------------------------------------------
// Buffers and packing for the layer kernels (analysis/src/simd/layer_kernels.hpp).

double* Workspace::Buffer::reserve(std::size_t n) {
  if (n > capacity_) {
    // Whole cache lines, so that a kernel's 8-wide loads of the last block stay inside.
    // (At least one line: aligned_alloc of 0 bytes may return null.)
    const std::size_t bytes = std::max<std::size_t>(64, (n * sizeof(double) + 63) / 64 * 64);
    auto* p = static_cast<double*>(std::aligned_alloc(64, bytes));
    if (!p) throw std::bad_alloc();
    data_.reset(p);
    capacity_ = bytes / sizeof(double);
  }
  return data_.get();
}

void Workspace::Buffer::Free::operator()(double* p) const noexcept { std::free(p); }

namespace {

using simd::padded;

// The kernels' view of layer L whose packed parameters are in S (written by pack()).
simd::LayerParams describe(const Layer& L, int in_stride, const Workspace::Layer& S) {
  simd::LayerParams p;
  p.n = L.spec.neurons;
  p.stride = padded(p.n);
  p.m = L.inputs;
  p.in_stride = in_stride;
  p.P = L.spec.P;
  p.Q = L.spec.Q;
  p.single_input = L.spec.single_input;
  p.tanh = L.spec.activation == Activation::Tanh;
  p.W = S.W.data();
  p.WT = p.single_input ? nullptr : S.WT.data();
  p.c = S.c.data();
  p.B = S.B.data();
  p.A = S.A.data();
  p.g = S.g.data();
  return p;
}

// Copies the parameters of L into S's packed arrays (zero padding) and describes them.
simd::LayerParams pack(const Layer& L, int in_stride, Workspace::Layer& S) {
  const Index n = L.spec.neurons, s = padded(L.spec.neurons);
  auto column = [&](Workspace::Buffer& buffer, Index cols, auto&& value) {
    double* d = buffer.reserve(static_cast<std::size_t>(std::max<Index>(cols, 1) * s));
    for (Index c = 0; c < cols; ++c)
      for (Index j = 0; j < s; ++j) d[c * s + j] = j < n ? value(j, c) : 0.0;
  };
  column(S.W, L.W.cols(), [&](Index j, Index c) { return L.W(j, c); });
  if (!L.spec.single_input) {
    double* wt = S.WT.reserve(static_cast<std::size_t>(n * in_stride));
    for (Index j = 0; j < n; ++j)
      for (Index i = 0; i < in_stride; ++i) wt[j * in_stride + i] = i < L.inputs ? L.W(j, i) : 0.0;
  }
  column(S.c, 1, [&](Index j, Index) { return L.c[j]; });
  column(S.B, L.spec.Q + 1, [&](Index j, Index c) { return L.B(j, c); });
  column(S.A, L.spec.P, [&](Index j, Index c) { return L.A(j, c); });
  column(S.g, 1, [&](Index j, Index) { return L.g[j]; });
  return describe(L, in_stride, S);
}

}  // namespace

// Runs every layer over the whole sequence in workspace.input, layer by layer: a layer's input
// sequence is complete before it runs because there are no recurrent or skipping connections
// between layers (paper section III.B). The kernels run eqs. (1)-(3) for 8 neurons at a time
// through all time steps.
void DynamicNetwork::forward(Workspace& ws, Index T, const NetworkState* initial) const {
  ws.layers.resize(layers_.size());
  const double* X = ws.input.data();
  int in_stride = padded(spec_.inputs);
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    if (static_cast<int>(l) == bypass_begin()) {  // the bypass stack reads the inputs too
      X = ws.input.data();
      in_stride = padded(spec_.inputs);
    }
    const Layer& L = layers_[l];
    Workspace::Layer& S = ws.layers[l];
    const simd::LayerParams p = pack(L, in_stride, S);
    const Index n = p.n, s = p.stride, P = p.P, Q = p.Q;
    double* phi = S.phi.reserve(static_cast<std::size_t>(s * (Q + T)));
    double* gamma = S.gamma.reserve(static_cast<std::size_t>(s * (P + T)));
    double* y = S.y.reserve(static_cast<std::size_t>(s * T));
    if (initial) assert(initial->layers.size() == layers_.size());
    for (Index q = 0; q < Q; ++q) {
      for (Index j = 0; j < s; ++j)
        phi[q * s + j] = initial && j < n ? initial->layers[l].phi(j, q) : 0.0;
    }
    for (Index q = 0; q < P; ++q) {
      for (Index j = 0; j < s; ++j)
        gamma[q * s + j] = initial && j < n ? initial->layers[l].gamma(j, q) : 0.0;
    }
    simd::forward(p, T, {X, phi, gamma, y});
    X = y;
    in_stride = p.stride;
  }
}

const double* DynamicNetwork::output(Workspace& ws, Index T) const {
  const double* main = ws.layers[static_cast<std::size_t>(bypass_begin()) - 1].y.data();
  if (!has_bypass()) return main;
  const double* bypass = ws.layers.back().y.data();
  const std::size_t n = static_cast<std::size_t>(padded(outputs()) * T);
  double* sum = ws.output.reserve(n);
  for (std::size_t i = 0; i < n; ++i) sum[i] = main[i] + bypass[i];
  return sum;
}

Matrix DynamicNetwork::simulate(const ConstMatrixRef& inputs, NetworkState* state) const {
  Workspace ws;
  return simulate(inputs, ws, state);
}

namespace {

// The inputs (T x n_u) into the padded input buffer (n_u rounded up to 8 rows per time step).
void load_inputs(const ConstMatrixRef& inputs, Workspace& ws) {
  const Index T = inputs.rows(), nu = inputs.cols(), s = padded(static_cast<int>(nu));
  double* X = ws.input.reserve(static_cast<std::size_t>(std::max<Index>(s * T, 1)));
  for (Index i = 0; i < nu; ++i) {
    const double* column = inputs.col(i).data();  // inner stride 1 (ConstMatrixRef)
    for (Index k = 0; k < T; ++k) X[k * s + i] = column[k];
  }
  for (Index k = 0; k < T; ++k)
    for (Index i = nu; i < s; ++i) X[k * s + i] = 0.0;
}

// The network's outputs (`y`, DynamicNetwork::output()) as T x n_y.
void read_outputs(const double* y, Index T, MatrixRef out) {
  const Index n = out.cols(), s = padded(static_cast<int>(n));
  for (Index k = 0; k < T; ++k)
    for (Index j = 0; j < n; ++j) out(k, j) = y[k * s + j];
}

void save_state(const std::vector<Layer>& layers, const Workspace& ws, Index T,
                NetworkState& state) {
  state.layers.resize(layers.size());
  for (std::size_t l = 0; l < layers.size(); ++l) {
    const Index n = layers[l].spec.neurons, P = layers[l].spec.P, Q = layers[l].spec.Q;
    const Index s = padded(static_cast<int>(n));
    // The last Q (P) buffer columns are the newest history, whether or not T >= Q (P).
    const double* phi = ws.layers[l].phi.data();
    const double* gamma = ws.layers[l].gamma.data();
    state.layers[l].phi.resize(n, Q);
    state.layers[l].gamma.resize(n, P);
    for (Index q = 0; q < Q; ++q)
      for (Index j = 0; j < n; ++j) state.layers[l].phi(j, q) = phi[(T + q) * s + j];
    for (Index q = 0; q < P; ++q)
      for (Index j = 0; j < n; ++j) state.layers[l].gamma(j, q) = gamma[(T + q) * s + j];
  }
}

}  // namespace

Matrix DynamicNetwork::simulate(const ConstMatrixRef& inputs, Workspace& ws,
                                NetworkState* state) const {
  assert(inputs.cols() == spec_.inputs);
  const Index T = inputs.rows();
  // Long runs go in blocks with the state carried between them, so that a layer's buffers stay
  // in cache (a 32-neuron layer over 100,000 samples is 25 MB per buffer). Every sum of the
  // kernels runs within one time step, so the blocks give exactly the single-pass result.
  constexpr Index kBlock = 2048;
  Matrix out(T, outputs());
  NetworkState local;
  NetworkState* carried = state;
  if (T > kBlock && !carried) {
    local = zero_state();
    carried = &local;
  }
  Index k0 = 0;
  do {  // at least once, so that an empty run still reports its state
    const Index n = std::min(kBlock, T - k0);
    load_inputs(inputs.middleRows(k0, n), ws);
    forward(ws, n, carried);
    if (carried) save_state(layers_, ws, n, *carried);
    read_outputs(output(ws, n), n, out.middleRows(k0, n));
    k0 += n;
  } while (k0 < T);
  return out;
}

double DynamicNetwork::loss_and_gradient(const ConstMatrixRef& inputs,
                                         const ConstMatrixRef& targets, const LossSpec& loss,
                                         Workspace& ws, Vector* gradient, Coordinates coordinates,
                                         const NetworkState* initial, Index* counted,
                                         Matrix* run_outputs) const {
  assert(inputs.cols() == spec_.inputs);
  assert(targets.cols() == outputs() && targets.rows() == inputs.rows());
  const Index T = inputs.rows();
  load_inputs(inputs, ws);
  forward(ws, T, initial);
  const double* y = output(ws, T);
  if (run_outputs) {
    run_outputs->resize(T, outputs());
    read_outputs(y, T, *run_outputs);
  }

  // Residual r = y - y_d; the loss adjoint ybar = dJ/dy. Anchored: within the window from k0
  // the compared output is y(k) - y(k0) + y_d(k0), so the residual is r(k) - r(k0).
  const Index ny = outputs(), sy = padded(static_cast<int>(ny));
  const bool need_gradient = gradient != nullptr;
  const std::size_t main_last = static_cast<std::size_t>(bypass_begin()) - 1;
  double* ybar = nullptr;
  if (need_gradient) {
    ybar = ws.layers[main_last].ybar.reserve(static_cast<std::size_t>(sy * T));
    std::fill(ybar, ybar + sy * T, 0.0);
  }
  double J = 0.0;
  Index count = 0;
  const Index H = loss.horizon > 0 ? loss.horizon : T;
  const bool anchored = loss.horizon > 0;
  // Anchors: consecutive windows from sample 0 (eval's protocol, and one window of T samples
  // without a horizon), or with anchor_stride a window from every anchor_stride-th sample from
  // the warm-up on, the windows overlapping.
  const bool every = anchored && loss.anchor_stride > 0;
  const Index first = every ? loss.warmup : 0, step = every ? loss.anchor_stride : H;
  for (Index k0 = first; k0 < T; k0 += step) {
    const Index k1 = std::min(T, k0 + H);
    for (Index k = std::max(k0, loss.warmup); k < k1; ++k) {
      double squared = 0.0;
      for (Index j = 0; j < ny; ++j) {
        double r = y[k * sy + j] - targets(k, j);
        if (anchored) r -= y[k0 * sy + j] - targets(k0, j);
        squared += r * r;
        if (need_gradient) {
          ybar[k * sy + j] += r;
          if (anchored) ybar[k0 * sy + j] -= r;  // the -dy(k0)/dtheta term of the anchor
        }
      }
      J += 0.5 * squared;
      ++count;
    }
  }
  if (counted) *counted = count;
  if (!need_gradient) return J;
  if (has_bypass()) {  // y is the sum of both stacks' outputs: both get the same adjoint
    double* bypass_ybar = ws.layers.back().ybar.reserve(static_cast<std::size_t>(sy * T));
    std::copy(ybar, ybar + sy * T, bypass_ybar);
  }

  gradient->setZero(parameter_count_);
  Vector& grad = *gradient;
  for (Index l = static_cast<Index>(layers_.size()) - 1; l >= 0; --l) {
    const Layer& L = layers_[l];
    const Offsets& o = offsets_[l];
    Workspace::Layer& S = ws.layers[l];
    // The first layer of a stack (main or bypass) reads the inputs, whose adjoint is not needed.
    const bool stack_start = l == 0 || l == bypass_begin();
    const int in_stride = stack_start ? padded(spec_.inputs) : padded(layers_[l - 1].spec.neurons);
    const simd::LayerParams p = describe(L, in_stride, S);  // packed by forward()
    const Index n = p.n, s = p.stride, P = p.P, Q = p.Q, D = std::max(P, Q);
    const double* X = stack_start ? ws.input.data() : ws.layers[l - 1].y.data();
    double* prev_ybar =
        stack_start ? nullptr
                    : ws.layers[l - 1].ybar.reserve(static_cast<std::size_t>(in_stride * T));
    simd::BackwardBuffers buffers{X,
                                  S.phi.data(),
                                  S.gamma.data(),
                                  S.y.data(),
                                  S.ybar.data(),
                                  S.delta.reserve(static_cast<std::size_t>(s * (T + D))),
                                  S.phibar.reserve(static_cast<std::size_t>(s * T)),
                                  prev_ybar,
                                  ws.scratch.reserve(static_cast<std::size_t>(8 * (P + Q + 2)))};
    simd::LayerGradients g{S.gW.reserve(static_cast<std::size_t>(s * L.W.cols())),
                           S.gc.reserve(static_cast<std::size_t>(s)),
                           S.gB.reserve(static_cast<std::size_t>(s * (Q + 1))),
                           S.gA.reserve(static_cast<std::size_t>(s * std::max<Index>(P, 1))),
                           S.gg.reserve(static_cast<std::size_t>(s))};
    simd::backward(p, T, buffers, g);

    for (Index c = 0; c < L.W.cols(); ++c)
      for (Index j = 0; j < n; ++j) grad[o.W + c * n + j] = g.W[c * s + j];
    if (L.spec.bias)
      for (Index j = 0; j < n; ++j) grad[o.c + j] = g.c[j];
    for (Index q = 0; q <= Q; ++q)
      for (Index j = 0; j < n; ++j) grad[o.B + q * n + j] = g.B[q * s + j];
    for (Index j = 0; j < n; ++j) {
      for (Index t = 0; t < P; ++t) {
        if (coordinates == Coordinates::RawA) {
          grad[o.theta + t * n + j] = g.A[t * s + j];
          continue;
        }
        // dJ/dtheta_t = sum_p dJ/da_p da_p/dtheta_t (the Jacobian row is P x P column-major).
        double sum = 0.0;
        for (Index q = 0; q < P; ++q) sum += L.A_jacobian(j, t * P + q) * g.A[q * s + j];
        grad[o.theta + t * n + j] = sum;
      }
      grad[o.g + j] = g.g[j];
    }
  }
  return J;
}

}  // namespace anemone::analysis
