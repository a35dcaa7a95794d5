#pragma once
// The linear start of `train --init linear` (docs/engine.md, Initialization): the network gets a
// bypass stack in parallel with its layers, a linear dynamic path from the inputs to each output,
// which starts as the best linear model of the training data while the main (nonlinear) stack
// starts with a zero output. A nonlinear model trained from a random start falls into poor minima
// (its poles stay far from the integrator a vehicle's depth and heading need); one that starts at
// the best linear model cannot start worse than it.
//
// The bypass (linear_bypass) for n_u inputs and n_y outputs:
//   layer 0: n_y (n_u + 1) identity neurons, P = Q = kBypassOrder, bias; neuron o (n_u + 1) + j
//            is output o's filter of input j (W: 1 on input j), and neuron o (n_u + 1) + n_u its
//            constant term (W: 0, c = 1)
//   layer 1: n_y static identity neurons; output o sums its own group (W: 1 there, 0 elsewhere)
// Every weight stays trainable (the selector pattern is only the start). With output o's ARX
// equation A_o(z) y = sum_j B_oj(z) u_j + c_o, neuron (o, j) gets denominator A_o and numerator
// B_oj, and the constant neuron A_o and c_o: their sum obeys the ARX recursion from a zero
// initial state, so the bypass's free run is the ARX model's (tested to rounding).
//
// Errors: anemone::Error when the network has no bypass of this shape or the ARX fit fails.

#include <vector>

#include "anemone/analysis/arx.hpp"
#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/network.hpp"

namespace anemone::analysis {

// P and Q of the bypass's dynamic layer: the largest orders of the ARX grid (na <= 4,
// nk + nb - 1 <= 4), so that any AIC choice fits with zero padding.
inline constexpr int kBypassOrder = 4;

// The bypass stack described above.
std::vector<LayerSpec> linear_bypass(int inputs, int outputs);
// True when `spec.bypass` has that shape (what --init linear needs).
bool has_linear_bypass(const NetworkSpec& spec);

// The ARX model (orders by AIC) of normalized training parts, as the bypass can hold it.
ArxModel fit_linear_model(const std::vector<Sequence>& train);

// Sets the bypass of `network` to `arx` (fitted on the network's normalized data); poles beyond
// the stable parametrization's radius are scaled inside it. Leaves the main stack as it is.
void set_bypass(DynamicNetwork& network, const ArxModel& arx);

// Zeroes the main stack's output layer (W and c), so that the main stack's output is exactly 0;
// the rows of the outputs in `except` keep their values.
void silence_main_stack(DynamicNetwork& network, const std::vector<int>& except = {});

// The dominant poles of a denominator's roots, as a denominator of order P: the roots taken by
// decreasing modulus, a complex root with its conjugate (skipped when only one slot is left), a
// real root alone, until P are taken or none is left; returns a_1..a_P of prod (1 - r z^-1)
// (zero-padded), every root scaled inside kPoleRadius - 1e-6.
Vector dominant_denominator(const std::vector<std::complex<double>>& roots, Index P);

// TrainOptions::linear_poles (`train --layer-poles linear`): every dynamic neuron of the main
// stack gets the dominant poles of its output's linear model (neuron i of a layer: output
// i mod n_y; the bypass's denominator, dominant_denominator() of order P), its numerator scaled
// so that its impulse response keeps the energy (H2 norm) the random draw gave it. Requires the
// linear bypass, set. The main stack then filters with the dynamics the linear model found (a
// Wiener-Hammerstein correction around the best linear model) instead of random fast poles.
void seed_layer_poles(DynamicNetwork& network);

// TrainOptions::random_outputs (`train --linear-outputs`): each listed output's group of the
// linear bypass is zeroed (numerators and denominators, its constant neuron's too, and its row of
// the summing layer), so that its linear path is silent for good (Adam holds the bypass) and the
// observer has no gain on it (its warm-up is the network's own output). With the main stack's
// rows of those outputs left as drawn (silence_main_stack()'s `except`), they start and train as
// with --init random, the others from the linear start. Requires the linear bypass; Error on an
// index out of range.
void release_outputs(DynamicNetwork& network, const std::vector<int>& outputs);

// Zeroes the bypass's summing layer, so that the bypass's output is exactly 0 (the held bypass
// of a random start, and of a linear start without enough data for the ARX fit).
void silence_bypass(DynamicNetwork& network);

// The bypass alone as a network (its layers as the main stack) and the copy of its parameters
// to and from the whole network's vector.
NetworkSpec bypass_only(const NetworkSpec& spec);
Vector bypass_parameters(const DynamicNetwork& network);
void set_bypass_parameters(DynamicNetwork& network, const Vector& parameters);

// Index in DynamicNetwork::layers() of the linear stack's first layer: the bypass when it has
// linear_bypass()'s shape, 0 when the main stack itself has it (the bypass alone, as the
// refinement trains it); -1 when there is none.
int linear_stack(const NetworkSpec& spec);

// The observer (InitialState::Observer, docs/engine.md): the network runs over the first
// `warmup` samples from a zero state while, at every sample with finite measurements, each
// output's constant neuron in the linear stack absorbs the difference between the measured and
// the network's output (its gamma corrected by that difference over its gain to the output).
// With the linear start every neuron of an output shares that output's denominator, so the
// linear stack's output then obeys the ARX recursion through the measured values: after at least
// kBypassOrder warm-up samples its state is the one the measurements imply (a linear system's
// initial state is recovered exactly, tested). Returns the whole network's state after the
// warm-up (the other layers as a zero-state run leaves them); `warmup_outputs` (optional)
// receives the corrected outputs of the warm-up samples. Requires linear_stack() >= 0 and
// 0 < warmup <= inputs.rows().
NetworkState observe_state(const DynamicNetwork& network, const ConstMatrixRef& inputs,
                           const ConstMatrixRef& outputs, Index warmup, Workspace& workspace,
                           Matrix* warmup_outputs = nullptr);

// The network's output over a whole sequence with the observer over its first `warmup` samples
// (those rows are the observer's corrected outputs; the rest is the free run). Without a linear
// stack, or with warmup 0, the plain zero-state free run.
Matrix simulate_observed(const DynamicNetwork& network, const ConstMatrixRef& inputs,
                         const ConstMatrixRef& outputs, Index warmup);

// The whole linear start on the training parts of `data` (split as train_batch() splits them):
// main stack drawn from `random`, bypass = ARX fit refined for options.linear_epochs L-BFGS
// iterations on the training loss (early-stopped on the validation parts), the main stack's poles
// seeded from it when options.linear_poles (seed_layer_poles()), main output zeroed.
// When the training parts are too short for the ARX fit, the bypass is silenced instead (its sum
// layer zero) and the layers keep their random draw.
void initialize_linear(DynamicNetwork& network, const std::vector<Sequence>& data,
                       const TrainOptions& options, Random& random);

}  // namespace anemone::analysis
