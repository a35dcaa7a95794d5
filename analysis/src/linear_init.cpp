// The linear start of `train --init linear` (linear_init.hpp, docs/engine.md Initialization).
#include "anemone/analysis/linear_init.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <string>

#include "anemone/analysis/random.hpp"
#include "anemone/schema/error.hpp"

namespace anemone::analysis {

std::vector<LayerSpec> linear_bypass(int inputs, int outputs) {
  return {LayerSpec{outputs * (inputs + 1), kBypassOrder, kBypassOrder, Activation::Identity, true,
                    false},
          LayerSpec{outputs, 0, 0, Activation::Identity, false, false}};
}

bool has_linear_bypass(const NetworkSpec& spec) {
  return spec.bypass == linear_bypass(spec.inputs, spec.outputs());
}

ArxModel fit_linear_model(const std::vector<Sequence>& train) {
  std::vector<Matrix> inputs, outputs;
  for (const Sequence& s : train) {
    inputs.push_back(s.inputs);
    outputs.push_back(s.outputs);
  }
  ArxOptions options;  // the evaluation baseline's grid, which kBypassOrder covers
  options.na_max = std::min(options.na_max, kBypassOrder);
  options.nb_max = std::min(options.nb_max, kBypassOrder);
  return fit_arx(inputs, outputs, options);
}

void set_bypass(DynamicNetwork& network, const ArxModel& arx) {
  if (!has_linear_bypass(network.spec()))
    throw Error("the network has no linear bypass (train --init linear builds one)");
  const int nu = network.inputs(), ny = network.outputs(), group = nu + 1;
  if (arx.inputs != nu || static_cast<int>(arx.channels.size()) != ny) {
    throw Error("the linear model has " + std::to_string(arx.inputs) + " inputs and " +
                std::to_string(arx.channels.size()) + " outputs, the network " +
                std::to_string(nu) + " and " + std::to_string(ny));
  }
  const int first = network.bypass_begin();
  const Layer& filters = network.layers()[static_cast<std::size_t>(first)];
  const Index n = filters.spec.neurons, P = filters.spec.P, Q = filters.spec.Q;
  Matrix W = Matrix::Zero(n, nu), B = Matrix::Zero(n, Q + 1), A = Matrix::Zero(n, P);
  Vector c = Vector::Zero(n), g = Vector::Ones(n);
  for (int o = 0; o < ny; ++o) {
    const ArxChannel& ch = arx.channels[static_cast<std::size_t>(o)];
    const Index na = ch.a.size(), nb = ch.orders.nb, nk = ch.orders.nk;
    if (na > P || nk + nb - 1 > Q)
      throw Error("the linear model's orders (" + describe(ch.orders) + ") exceed the bypass's");
    Vector a = Vector::Zero(P);
    a.head(na) = ch.a;
    // The stable parametrization holds poles up to kPoleRadius; a stabilized ARX fit may reach
    // 1 - 1e-6. Scaling a_p by s^p scales every root by s.
    const double radius = max_pole_modulus(a.head(na));
    const double limit = kPoleRadius - 1e-6;
    if (radius > limit) {
      double scale = 1.0;
      for (Index p = 0; p < na; ++p) {
        scale *= limit / radius;
        a[p] *= scale;
      }
    }
    for (int j = 0; j <= nu; ++j) {
      const Index neuron = o * group + j;
      A.row(neuron) = a.transpose();
      if (j < nu) {
        W(neuron, j) = 1.0;
        for (Index i = 0; i < nb; ++i) B(neuron, nk + i) = ch.b(j, i);
      } else {
        c[neuron] = 1.0;  // the constant term: c_o / A_o(z) from the first sample on
        B(neuron, 0) = ch.c;
      }
    }
  }
  network.set_layer(first, W, c, B, g);
  network.set_raw_a(first, A);
  Matrix sum = Matrix::Zero(ny, n);
  for (int o = 0; o < ny; ++o) sum.block(o, Index{o} * group, 1, group).setOnes();
  network.set_layer(first + 1, sum, Vector::Zero(ny), Matrix::Ones(ny, 1), Vector::Ones(ny));
}

void silence_main_stack(DynamicNetwork& network, const std::vector<int>& except) {
  const int last = network.bypass_begin() - 1;
  const Layer& L = network.layers()[static_cast<std::size_t>(last)];
  Matrix W = Matrix::Zero(L.W.rows(), L.W.cols());
  Vector c = Vector::Zero(L.c.size());
  for (int o : except) {
    if (o < 0 || o >= W.rows()) continue;  // release_outputs() refuses it
    W.row(o) = L.W.row(o);
    c[o] = L.c[o];
  }
  network.set_layer(last, W, c, L.B, L.g);
}

Vector dominant_denominator(const std::vector<std::complex<double>>& roots, Index P) {
  std::vector<std::complex<double>> sorted = roots;
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](auto a, auto b) { return std::abs(a) > std::abs(b); });
  const double limit = kPoleRadius - 1e-6;
  std::vector<std::complex<double>> taken;
  for (const auto& r : sorted) {
    if (static_cast<Index>(taken.size()) >= P) break;
    const bool is_complex = std::abs(r.imag()) > 1e-12 * std::max(1.0, std::abs(r));
    if (is_complex && r.imag() < 0) continue;  // its conjugate is taken with it
    if (is_complex && static_cast<Index>(taken.size()) + 2 > P) continue;
    const std::complex<double> z = std::abs(r) > limit ? r * (limit / std::abs(r)) : r;
    taken.push_back(is_complex ? z : std::complex<double>(z.real(), 0.0));
    if (is_complex) taken.push_back(std::conj(taken.back()));
  }
  // prod (1 - r z^-1): coefficients of z^0..z^-n.
  std::vector<std::complex<double>> poly = {1.0};
  for (const auto& r : taken) {
    poly.push_back(0.0);
    for (std::size_t i = poly.size() - 1; i > 0; --i) poly[i] -= r * poly[i - 1];
  }
  Vector a = Vector::Zero(P);
  for (std::size_t i = 1; i < poly.size(); ++i) a[static_cast<Index>(i) - 1] = poly[i].real();
  return a;
}

namespace {

// Energy of the impulse response of B(z) / (1 + a_1 z^-1 + ...), over enough samples for poles
// of modulus up to `radius` to decay by 1e-6 (at most 10^6).
double impulse_energy(const Vector& b, const Vector& a, double radius) {
  const Index n = static_cast<Index>(std::min(
      1e6, std::max(100.0, std::log(1e-6) / std::log(std::clamp(radius, 1e-3, kPoleRadius)))));
  Vector h = Vector::Zero(n);
  double energy = 0.0;
  for (Index k = 0; k < n; ++k) {
    double v = k < b.size() ? b[k] : 0.0;
    for (Index p = 0; p < a.size() && p < k; ++p) v -= a[p] * h[k - 1 - p];
    h[k] = v;
    energy += v * v;
  }
  return energy;
}

double modulus(const Vector& a) { return a.size() == 0 ? 0.0 : max_pole_modulus(a); }

}  // namespace

void seed_layer_poles(DynamicNetwork& network) {
  if (!has_linear_bypass(network.spec()))
    throw Error("the network has no linear bypass (train --init linear builds one)");
  const int ny = network.outputs(), group = network.inputs() + 1;
  const int first = network.bypass_begin();
  if (ny < 1) return;
  for (int l = 0; l < first; ++l) {
    const Layer L = network.layers()[static_cast<std::size_t>(l)];  // a copy: set below
    const Index P = L.spec.P;
    if (P == 0) continue;
    Matrix A = L.A, B = L.B;
    for (Index i = 0; i < L.spec.neurons; ++i) {
      const int o = static_cast<int>(i % ny);
      const Vector a = dominant_denominator(network.poles(first, o * group), P);
      const Vector old_a = A.row(i).transpose();
      const Vector b = B.row(i).transpose();
      const double before = impulse_energy(b, old_a, modulus(old_a));
      const double after = impulse_energy(b, a, modulus(a));
      if (after > 0 && std::isfinite(after)) B.row(i) *= std::sqrt(before / after);
      A.row(i) = a.transpose();
    }
    network.set_layer(l, L.W, L.c, B, L.g);
    network.set_raw_a(l, A);
  }
}

void release_outputs(DynamicNetwork& network, const std::vector<int>& outputs) {
  if (outputs.empty()) return;
  if (!has_linear_bypass(network.spec()))
    throw Error("the network has no linear bypass (train --init linear builds one)");
  const int first = network.bypass_begin(), ny = network.outputs();
  const Index group = network.inputs() + 1;
  Layer filters = network.layers()[static_cast<std::size_t>(first)];
  Layer sum = network.layers()[static_cast<std::size_t>(first) + 1];
  Matrix A = network.raw_a(first);
  for (int o : outputs) {
    if (o < 0 || o >= ny) {
      throw Error("output " + std::to_string(o) + " does not exist (the network has " +
                  std::to_string(ny) + ")");
    }
    filters.B.middleRows(o * group, group).setZero();
    A.middleRows(o * group, group).setZero();
    sum.W.row(o).setZero();  // no gain to the output: the observer leaves it alone too
  }
  network.set_layer(first, filters.W, filters.c, filters.B, filters.g);
  network.set_raw_a(first, A);
  network.set_layer(first + 1, sum.W, sum.c, sum.B, sum.g);
}

NetworkSpec bypass_only(const NetworkSpec& spec) {
  NetworkSpec only;
  only.inputs = spec.inputs;
  only.layers = spec.bypass;
  return only;
}

Vector bypass_parameters(const DynamicNetwork& network) {
  const Index begin = network.offsets(network.bypass_begin()).W;
  return network.parameters().segment(begin, network.parameter_count() - begin);
}

void set_bypass_parameters(DynamicNetwork& network, const Vector& parameters) {
  Vector all = network.parameters();
  const Index begin = network.offsets(network.bypass_begin()).W;
  if (parameters.size() != all.size() - begin) {
    throw Error("bypass parameter vector has " + std::to_string(parameters.size()) +
                " entries, the bypass " + std::to_string(all.size() - begin));
  }
  all.segment(begin, parameters.size()) = parameters;
  network.set_parameters(all);
}

int linear_stack(const NetworkSpec& spec) {
  if (has_linear_bypass(spec)) return static_cast<int>(spec.layers.size());
  if (spec.bypass.empty() && spec.layers == linear_bypass(spec.inputs, spec.outputs())) return 0;
  return -1;
}

namespace {

// The linear stack's dynamic layer run sample by sample over [0, w) from a zero state, its
// output added to `base` (the rest of the network's output); with `measured`, the observer's
// corrections. Returns the stack's output (T x n_y) and leaves the layer's histories in `state`.
Matrix run_linear_stack(const DynamicNetwork& network, int first, const ConstMatrixRef& inputs,
                        Index w, const Matrix& base, const ConstMatrixRef* measured,
                        NetworkState::Layer& state) {
  const Layer& F = network.layers()[static_cast<std::size_t>(first)];
  const Layer& S = network.layers()[static_cast<std::size_t>(first) + 1];
  const Index n = F.spec.neurons, P = F.spec.P, Q = F.spec.Q, ny = network.outputs();
  const Index group = network.inputs() + 1;
  // Histories, newest first: phi(k-1..k-Q), gamma(k-1..k-P).
  Matrix phi = Matrix::Zero(n, Q + 1), gamma = Matrix::Zero(n, P + 1);
  Matrix out(w, ny);
  for (Index k = 0; k < w; ++k) {
    for (Index q = Q; q >= 1; --q) phi.col(q) = phi.col(q - 1);
    for (Index p = P; p >= 1; --p) gamma.col(p) = gamma.col(p - 1);
    phi.col(0).noalias() = F.W * inputs.row(k).transpose();  // no temporary per sample
    phi.col(0) += F.c;
    for (Index j = 0; j < n; ++j) {
      double v = 0.0;
      for (Index q = 0; q <= Q; ++q) v += F.B(j, q) * phi(j, q);
      for (Index p = 1; p <= P; ++p) v -= F.A(j, p - 1) * gamma(j, p);
      gamma(j, 0) = v;
    }
    auto output = [&](Index o) {
      double sum = 0.0;
      for (Index j = 0; j < n; ++j) sum += S.W(o, j) * F.g[j] * gamma(j, 0);
      return S.g[o] * S.B(o, 0) * (sum + S.c[o]);
    };
    for (Index o = 0; o < ny; ++o) {
      if (measured && std::isfinite((*measured)(k, o))) {
        const Index c = o * group + group - 1;  // output o's constant neuron
        const double gain = S.g[o] * S.B(o, 0) * S.W(o, c) * F.g[c];
        const double error = (*measured)(k, o) - base(k, o) - output(o);
        if (std::abs(gain) > 1e-12 && std::isfinite(error)) gamma(c, 0) += error / gain;
      }
    }
    for (Index o = 0; o < ny; ++o) out(k, o) = output(o);
  }
  // NetworkState: oldest first.
  state.phi.resize(n, Q);
  state.gamma.resize(n, P);
  for (Index q = 0; q < Q; ++q) state.phi.col(q) = phi.col(Q - 1 - q);
  for (Index p = 0; p < P; ++p) state.gamma.col(p) = gamma.col(P - 1 - p);
  return out;
}

}  // namespace

void silence_bypass(DynamicNetwork& network) {
  const int sum = network.bypass_begin() + 1;
  const Layer& S = network.layers()[static_cast<std::size_t>(sum)];
  network.set_layer(sum, Matrix::Zero(S.W.rows(), S.W.cols()), Vector::Zero(S.c.size()), S.B, S.g);
}

NetworkState observe_state(const DynamicNetwork& network, const ConstMatrixRef& inputs,
                           const ConstMatrixRef& outputs, Index warmup, Workspace& workspace,
                           Matrix* warmup_outputs) {
  const int first = linear_stack(network.spec());
  if (first < 0) throw Error("the initial-state observer needs a linear stack (--init linear)");
  const Index w = warmup;
  if (w <= 0 || w > inputs.rows()) throw Error("the observer's warm-up must be within the data");
  NetworkState state = network.zero_state();
  const Matrix whole = network.simulate(inputs.topRows(w), workspace, &state);
  // The rest of the network (the other stack) is the zero-state output minus the linear stack's.
  NetworkState::Layer scratch;
  const Matrix plain =
      run_linear_stack(network, first, inputs, w, Matrix::Zero(w, whole.cols()), nullptr, scratch);
  const Matrix rest = whole - plain;
  const ConstMatrixRef measured = outputs.topRows(w);
  const Matrix observed = run_linear_stack(network, first, inputs, w, rest, &measured,
                                           state.layers[static_cast<std::size_t>(first)]);
  if (warmup_outputs) *warmup_outputs = rest + observed;
  return state;
}

Matrix simulate_observed(const DynamicNetwork& network, const ConstMatrixRef& inputs,
                         const ConstMatrixRef& outputs, Index warmup) {
  const Index T = inputs.rows();
  const Index w = std::min(warmup, T);
  if (linear_stack(network.spec()) < 0 || w <= 0) return network.simulate(inputs);
  Workspace workspace;
  Matrix head;
  NetworkState state = observe_state(network, inputs, outputs, w, workspace, &head);
  Matrix out(T, network.outputs());
  out.topRows(w) = head;
  if (T > w) out.bottomRows(T - w) = network.simulate(inputs.bottomRows(T - w), workspace, &state);
  return out;
}

void initialize_linear(DynamicNetwork& network, const std::vector<Sequence>& data,
                       const TrainOptions& options, Random& random) {
  if (!has_linear_bypass(network.spec())) {
    throw Error(
        "--init linear needs the network's linear bypass (train builds it with "
        "--init linear; a --layers spec with its own '+' bypass needs --init random)");
  }
  network.initialize(random, options.init);
  ArxModel arx;
  try {
    // A cross-validation fold's linear start sees its training parts only, never its validation
    // block (TrainOptions::val_folds); otherwise all the data, as eval's ARX baseline.
    arx = fit_linear_model(options.val_folds > 0 || !options.val_sequences.empty()
                               ? split_data(data, options).train
                               : data);
  } catch (const Error&) {
    // Too little data for the ARX grid (segments shorter than its largest lags): no linear
    // model to start from, so the bypass stays silent (its sum layer zero, held by Adam) and the
    // layers start from their random draw, as with --init random.
    silence_bypass(network);
    return;
  }
  set_bypass(network, arx);
  if (options.linear_epochs > 0) {
    // Output-error refinement: the bypass alone, on the loss the network is trained on, from the
    // ARX fit (epoch 0, kept unless an iteration beats it on the validation parts).
    DynamicNetwork linear(bypass_only(network.spec()));
    linear.set_parameters(bypass_parameters(network));
    TrainOptions o = options;
    o.init_kind = InitKind::Random;
    o.initialize = false;
    o.optimizer = OptimizerKind::Lbfgs;
    o.epochs = options.linear_epochs;
    TrainerState state;
    train_batch(linear, data, o, state);
    set_bypass_parameters(network, linear.parameters());
  }
  if (options.linear_poles) seed_layer_poles(network);
  release_outputs(network, options.random_outputs);
  silence_main_stack(network, options.random_outputs);
}

}  // namespace anemone::analysis
