#pragma once
// The paper's dynamic neural network: layers of neurons with an IIR filter inside.
//
// Neuron j of a layer with inputs x_i (the normalized control vector for the first layer, the
// previous layer's outputs after that), discrete time k (docs/engine.md has the full text):
//
//   phi_j(k)   = sum_i w_ji x_i(k) + c_j                          (paper eq. 1, c_j: bias)
//   gamma_j(k) = sum_{q=0..Q} b_jq phi_j(k-q) - sum_{p=1..P} a_jp gamma_j(k-p)         (eq. 2)
//   y_j(k)     = F(g_j gamma_j(k)),  F = tanh or identity                              (eq. 3)
//
// Layers are fully connected between neighbours (a `single_input` layer connects neuron j to
// input j only: the paper's input layer). Filter states start at zero unless a NetworkState is
// given, which carries phi and gamma histories from one call to the next.
//
// Stability: the denominator of every neuron is parametrized by reflection coefficients
// k_p = tanh(theta_p), mapped to a_1..a_P by the step-up (Levinson) recursion and scaled so that
// every pole of 1 + a_1 z^-1 + ... + a_P z^-P lies in |z| <= kPoleRadius = 1 - 1e-4, whatever
// theta is (theta_to_a below), so no optimizer step can make a neuron unstable. The
// trainable parameters are theta; a is derived. set_raw_a() converts a given stable a back to
// theta (step-down recursion), and gradients are available with respect to theta (what the
// optimizers use) or to raw a (what the test vectors give).
//
// Parameter vector layout (parameters(), gradients): layer after layer; within a layer, blocks
// in this order, each column-major (neuron index fastest):
//   W      n x m  (n x 1 for a single_input layer: w_j multiplies input j)
//   c      n      (only when the layer has a bias)
//   B      n x (Q+1), column q = b_q of every neuron
//   theta  n x P,     column p-1 = theta_p of every neuron
//   g      n
// where n = neurons, m = the layer's inputs.
//
// Threading: a DynamicNetwork is immutable during simulate()/loss_and_gradient(), which are
// const and may run concurrently on one network, each caller with its own Workspace and state.
// Errors: validate() and set_* throw anemone::Error for bad specifications or shapes a user can
// cause; mismatched shapes in the numeric calls are programmer errors (assert).

#include <complex>
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/analysis/eigen.hpp"

namespace anemone {
class Random;
}  // namespace anemone

namespace anemone::analysis {

using anemone::Random;

enum class Activation { Tanh, Identity };
std::string_view to_string(Activation activation);
// "tanh" or "identity"; throws Error naming the accepted values otherwise.
Activation parse_activation(std::string_view text);

// What the first layer of a standard network is: single-input dynamic neurons, one per input
// channel (the paper's input layer), or a pass-through of the normalized inputs (no layer).
enum class InputLayer { Pass, Dynamic };
std::string_view to_string(InputLayer input_layer);
InputLayer parse_input_layer(std::string_view text);

// The largest IIR order P or Q of a neuron. Identification uses orders of 1 to 4 (the paper's
// are 1 and 2); the cost grows about as P^3 and an epoch at P = 3000 ran for minutes without a
// chance to stop, so larger orders are refused.
constexpr int kMaxFilterOrder = 100;

// One layer of dynamic neurons. P = Q = 0 is a static neuron (y = F(g b_0 phi)).
struct LayerSpec {
  int neurons = 1;
  int P = 2;  // feedback order (denominator a_1..a_P)
  int Q = 2;  // feed-forward order (numerator b_0..b_Q)
  Activation activation = Activation::Tanh;
  bool bias = true;
  bool single_input = false;  // neuron j sees input j only; requires neurons == layer inputs

  bool operator==(const LayerSpec&) const = default;
};

// The architecture: input count and the layers in order (the last is the output layer).
//
// `bypass` (optional) is a second stack of layers in parallel with `layers`: it reads the same
// inputs and its last layer has one neuron per output; the network's output is the sum of the
// two stacks' outputs. `train --init linear` puts the best linear model of the training data
// there (a linear dynamic path, docs/engine.md "Initialization"), so that the nonlinear stack
// only has to learn what the linear model misses.
struct NetworkSpec {
  int inputs = 1;
  std::vector<LayerSpec> layers;
  std::vector<LayerSpec> bypass;

  int outputs() const { return layers.empty() ? 0 : layers.back().neurons; }
  // Throws anemone::Error explaining the first problem: no layers, a count < 1, negative P or Q,
  // a single_input layer whose size differs from its inputs, a bypass whose output size differs.
  void validate() const;
  // The length of the parameter vector (layout above) of a valid spec, computed without
  // allocating anything (saturating at the largest Index instead of overflowing), so that a
  // damaged size can be refused before a network is built from it.
  Index parameter_count() const;
  bool operator==(const NetworkSpec&) const = default;
};

// The architectures the command line builds: [input layer] -> hidden (tanh) ... -> output.
struct ArchitectureOptions {
  int inputs = 3;
  int outputs = 2;
  InputLayer input_layer = InputLayer::Pass;
  std::vector<int> hidden = {16};  // sizes of the hidden layers, in order; may be empty
  int P = 2;
  int Q = 2;
  Activation output_activation = Activation::Identity;
  bool bias = true;
};
NetworkSpec make_network_spec(const ArchitectureOptions& options);

// The `train --layers` grammar (docs/cli.md): layers from input to output, separated by commas,
// optionally followed by "+" and the bypass stack's layers (NetworkSpec::bypass),
//   LAYERS = LAYER { "," LAYER } [ "+" LAYER { "," LAYER } ]
//   LAYER  = NEURONS ":" P ":" Q { ":" OPTION }
//   OPTION = "tanh" | "identity" | "nobias" | "single"
// Activation: tanh unless given, except the last (output) layer, which is identity unless given.
// `nobias`: no bias c_j. `single`: a single-input layer (neuron j sees input j only, so NEURONS
// must equal the layer's inputs). The last layer must have one neuron per output channel.
// Spaces are ignored. Throws anemone::Error naming the layer and what is wrong; `output_names`
// (one per output channel) appear in the message about the output layer's size.
inline constexpr const char* kLayerGrammar = "NEURONS:P:Q[:tanh|identity][:nobias][:single]";
NetworkSpec parse_layers(const std::string& text, int inputs,
                         const std::vector<std::string>& output_names);
// The --layers text that rebuilds `spec`, every field explicit ("8:2:2:tanh,2:2:2:identity").
std::string layers_text(const NetworkSpec& spec);

// How initialize() draws the parameters (docs/engine.md explains the choice).
struct InitOptions {
  double theta_range = 0.5;  // theta_p ~ U(-r, r): reflection coefficients |k| < tanh(r)
  double b_scale = 1.0;      // b_q ~ U(-s, s), s = b_scale / sqrt(Q + 1)
  double g = 1.0;            // initial slope of every neuron
};

// Filter memory of the whole network between calls: per layer, the last Q values of phi and the
// last P values of gamma of every neuron, oldest first (column 0 is the oldest). The layers are
// those of DynamicNetwork::layers(): the main stack's, then the bypass stack's.
struct NetworkState {
  struct Layer {
    Matrix phi;    // neurons x Q
    Matrix gamma;  // neurons x P
  };
  std::vector<Layer> layers;
};

// What the loss counts. With horizon H > 0 the output is anchored in consecutive windows of H
// samples from the sequence's first sample: within a window starting at k0 the compared output
// is y(k) - y(k0) + y_d(k0) (DESIGN.md Evaluation); the filters run freely through all windows.
//
// With anchor_stride s >= 1 (and H > 0) there is instead a window of H samples from every s-th
// sample from the warm-up on (k0 = warmup, warmup + s, ...; the last ones cut at T), each
// anchored at its own start, so every sample is compared against many anchors: the loss sums
// 1/2 ||r(k) - r(k0)||^2 over every (k0, k) pair, r = y - y_d, and counts pairs. This is the
// training objective for a horizon (every phase of eval's anchors); eval itself uses s = 0.
struct LossSpec {
  Index warmup = 0;   // samples at the start excluded from the loss (they still run the filters)
  Index horizon = 0;  // 0: no anchoring (pure simulation error)
  Index anchor_stride = 0;  // 0: consecutive windows from sample 0; s: a window from every s-th
};

// Coordinates of the denominator entries of a gradient.
enum class Coordinates {
  Theta,  // dJ/dtheta, matching parameters(): what optimizers use
  RawA    // dJ/da_p in the theta slots: the raw denominator (the test vectors' convention)
};

// Buffers reused by simulate()/loss_and_gradient() to avoid reallocation; one per thread. The
// layout is the layer kernels' (analysis/src/simd/layer_kernels.hpp): neurons padded to a
// multiple of 8, column-major, 64-byte aligned; callers treat a Workspace as opaque.
struct Workspace {
  // Uninitialized, 64-byte aligned storage for doubles that only grows.
  class Buffer {
   public:
    double* data() { return data_.get(); }
    const double* data() const { return data_.get(); }
    // At least n doubles; the contents are unspecified after a growth.
    double* reserve(std::size_t n);

   private:
    struct Free {
      void operator()(double* p) const noexcept;
    };
    std::unique_ptr<double[], Free> data_;
    std::size_t capacity_ = 0;
  };
  struct Layer {
    Buffer phi, gamma, y, ybar, delta, phibar;  // states and adjoints over time
    Buffer W, WT, c, B, A, g;                   // the parameters, packed
    Buffer gW, gc, gB, gA, gg;                  // their gradients, packed
  };
  std::vector<Layer> layers;
  Buffer input;   // padded inputs x T
  Buffer output;  // with a bypass: the sum of both stacks' outputs, padded outputs x T
  Buffer scratch;
};

// A neuron's parameters, as stored in one layer (structure of arrays across neurons).
struct Layer {
  LayerSpec spec;
  int inputs = 0;
  Matrix W;           // n x m (n x 1 when single_input)
  Vector c;           // n (zeros and not trained when !spec.bias)
  Matrix B;           // n x (Q+1)
  Matrix theta;       // n x P, trained
  Matrix A;           // n x P, derived from theta by the step-up recursion
  Matrix A_jacobian;  // n x P*P, derived: row j is da/dtheta of neuron j (P x P, column-major)
  Vector g;           // n
};

class DynamicNetwork {
 public:
  // Zero parameters except g = 1 and b_0 = 1; call initialize() or set_parameters().
  // Throws Error when spec.validate() does.
  explicit DynamicNetwork(NetworkSpec spec);

  const NetworkSpec& spec() const { return spec_; }
  int inputs() const { return spec_.inputs; }
  int outputs() const { return spec_.outputs(); }
  // Every layer: the main stack's (spec().layers), then the bypass stack's (spec().bypass).
  const std::vector<Layer>& layers() const { return layers_; }
  // Index in layers() of the bypass stack's first layer (layers().size() when there is none).
  int bypass_begin() const { return static_cast<int>(spec_.layers.size()); }
  bool has_bypass() const { return !spec_.bypass.empty(); }

  Index parameter_count() const { return parameter_count_; }
  // The flat parameter vector (layout in the header comment) and its inverse.
  Vector parameters() const;
  void set_parameters(const ConstVectorRef& parameters);  // Error on a size mismatch
  // Draws every parameter from `random` (the one seeded generator of the run).
  void initialize(Random& random, const InitOptions& options = {});

  // Raw denominator of a layer, neurons x P, column p-1 = a_p.
  const Matrix& raw_a(int layer) const { return layers_.at(layer).A; }
  // Sets the denominator to exactly `a` and theta to its reflection form (step-down recursion;
  // theta_to_a(theta) reproduces `a` to rounding, and the next set_parameters() or
  // update_denominators() re-derives a from theta). Error when a row has a pole with
  // |z| >= kPoleRadius (|k_p| >= 1 in the step-down recursion) or the shape is wrong.
  void set_raw_a(int layer, const ConstMatrixRef& a);
  // Direct access to the other parameter blocks for tests and model import; Error on shapes.
  void set_layer(int layer, const ConstMatrixRef& W, const ConstVectorRef& c,
                 const ConstMatrixRef& B, const ConstVectorRef& g);
  // The poles of neuron `neuron` of `layer`: the roots of z^P + a_1 z^(P-1) + ... + a_P, from
  // the eigenvalues of the companion matrix. Empty for P = 0.
  std::vector<std::complex<double>> poles(int layer, int neuron) const;
  // max |pole| over every neuron of every layer (0 when no layer has P > 0).
  double max_pole_modulus() const;

  // A zero state (the filters' initial condition).
  NetworkState zero_state() const;

  // Free run over `inputs` (T x n_u, normalized); returns T x n_y. When `state` is given the
  // filters start from it and it holds the final state afterwards, so consecutive calls are one
  // continuous run.
  Matrix simulate(const ConstMatrixRef& inputs, NetworkState* state = nullptr) const;
  Matrix simulate(const ConstMatrixRef& inputs, Workspace& workspace,
                  NetworkState* state = nullptr) const;

  // J = 1/2 sum_{k >= warmup} ||y_d(k) - y(k)||^2 (anchored per `loss.horizon`), over a run from
  // `initial` (zero state when null). When `gradient` is non-null it is resized to
  // parameter_count() and receives dJ/dparameters by backpropagation through time (exact; the
  // initial state is held constant). `counted` (optional) receives the number of samples in the
  // loss. `run_outputs` (optional) receives the T x n_y free-run outputs.
  double loss_and_gradient(const ConstMatrixRef& inputs, const ConstMatrixRef& targets,
                           const LossSpec& loss, Workspace& workspace, Vector* gradient,
                           Coordinates coordinates = Coordinates::Theta,
                           const NetworkState* initial = nullptr, Index* counted = nullptr,
                           Matrix* run_outputs = nullptr) const;

  // Offsets of each layer's blocks in the parameter vector.
  struct Offsets {
    Index W = 0, c = 0, B = 0, theta = 0, g = 0, end = 0;
  };
  const Offsets& offsets(int layer) const { return offsets_.at(layer); }

  // Re-derives A (and A_jacobian) from theta for every layer (after a direct change of
  // Layer::theta).
  void update_denominators();
  // Mutable layer access for trainers that update parameters in place (the online trainer);
  // call update_denominators() after changing theta.
  std::vector<Layer>& mutable_layers() { return layers_; }

 private:
  void forward(Workspace& workspace, Index T, const NetworkState* initial) const;
  // The network's output after forward(): the last layer's y, or with a bypass the sum of both
  // stacks' last layers (written into workspace.output).
  const double* output(Workspace& workspace, Index T) const;

  NetworkSpec spec_;
  std::vector<Layer> layers_;
  std::vector<Offsets> offsets_;
  Index parameter_count_ = 0;
};

// Which build of the layer kernels this process runs: on x86-64 "avx512" (the CPU has AVX-512F)
// or "generic" (the environment variable ANEMONE_SIMD=generic forces it); on arm64
// "generic-arm64", which rounds unlike x86-64's generic build (FMA contraction:
// docs/RELIABILITY.md, "Portability"). Fixed for the life of the process. The builds round
// differently, so a seed reproduces bit for bit within one build, and a sweep never mixes the
// results of two (sweeps/store.hpp).
std::string_view kernel_build();

// Reflection-coefficient parametrization of one denominator, exposed for the trainers and tests:
//   k_p = tanh(theta_p),  a^ = step_up(k),  a_p = rho^p a^_p,  rho = kPoleRadius.
// Every |k_p| <= 1 puts the roots of a^ in the closed unit disk; the scaling by rho^p maps a root
// z to rho z, so every pole has |z| <= rho < 1 with a margin that floating point can certify.
// DESIGN.md's example (clamp |k| <= 1 - 1e-9) is not enough on its own: with k_1 -> 1,
// k_2 -> -1 a pole sits within ~delta^2 of the circle (delta = 1 - |k|), i.e. on it in double
// precision, and companion eigenvalues of a double root near the circle carry errors ~1e-8.
// rho = 1 - 1e-4 still allows time constants of 10^4 samples. When `jacobian` is non-null it
// receives da/dtheta (P x P).
constexpr double kPoleRadius = 1.0 - 1e-4;
void theta_to_a(const ConstVectorRef& theta, VectorRef a, Matrix* jacobian = nullptr);
// Inverse: theta = atanh(step_down(a_p / rho^p)). Returns false (theta untouched) when some
// |k_p| >= 1, i.e. the polynomial has a root on or outside the circle of radius rho.
bool a_to_theta(const ConstVectorRef& a, VectorRef theta);
// Roots of z^P + a_1 z^(P-1) + ... + a_P (companion-matrix eigenvalues).
std::vector<std::complex<double>> polynomial_roots(const ConstVectorRef& a);

}  // namespace anemone::analysis
