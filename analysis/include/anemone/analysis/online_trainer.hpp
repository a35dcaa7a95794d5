#pragma once
// The paper's online trainer: per-sample gradient steps with forward sensitivities, used in the
// paper's "prediction mode" (the model adapts while the mission runs).
//
// At each sample k the trainer (1) runs the network one step on the input u(k) with the current
// parameters and returns that output y(k) (the prediction, made before seeing y_d(k)); (2)
// computes the error e = y_d(k) - y(k) and updates v(k+1) = v(k) + eta e dy/dv (paper eq. 10)
// with the corrected equations of DESIGN.md:
//
//   S_w_i(k) = sum_q b_q x_i(k-q) - sum_p a_p S_w_i(k-p)         (eq. 11, both variants)
//   S_b_q(k) = phi(k-q)  [- sum_p a_p S_b_q(k-p)]                (eq. 13, + sign)
//   S_a_p(k) = -gamma(k-p) [- sum_j a_j S_a_p(k-j)]              (eq. 12)
//   dy/dv = F'(g gamma) g S_v,  dy/dg = F'(g gamma) gamma        (eq. 14)
//
// The bracketed recursive terms are dropped by the `truncated` variant (the paper, after Back &
// Tsoi) and kept by `recursive` (exact forward sensitivities within each neuron). The bias is a
// weight on a constant input (S_c by eq. 11 with x = 1). Between layers both variants use the
// instantaneous b_0 path (eqs. 16-21 corrected), with delta = -dJ/dgamma:
//
//   output neuron j: delta_j = e_j F'(g_j gamma_j) g_j                                 (eq. 19)
//   hidden neuron i: delta_i = F'(g_i gamma_i) g_i sum_j delta_j b0_j w_ji             (eq. 20)
//   v += eta delta S_v;  g += eta ebar F'(g gamma) gamma, ebar = e_j or sum_j delta_j b0_j w_ji
//
// The denominators are trained through the network's stable parametrization: the a-sensitivities
// are mapped to theta by the step-up Jacobian (S_theta = (da/dtheta)^T S_a), so adaptation can
// never move a pole outside |z| <= kPoleRadius. All deltas are computed with the parameters of
// step k, then every layer is updated. An update that would make a parameter non-finite is
// skipped and counted (skipped_updates()), as is a step whose measurement is missing (NaN).
// A network with a bypass outputs the sum of both stacks, and both output layers see its error;
// the linear start's bypass (linear_init.hpp) is held fixed, as the batch trainer holds it.
//
// Data are normalized (as for the batch trainer). Lifetime: the trainer holds a reference to
// the network, which it modifies; the network must outlive it. Not thread-safe.

#include <cstdint>
#include <string_view>
#include <vector>

#include "anemone/analysis/eigen.hpp"
#include "anemone/analysis/network.hpp"

namespace anemone::analysis {

enum class OnlineVariant { Truncated, Recursive };
std::string_view to_string(OnlineVariant variant);
OnlineVariant parse_online_variant(std::string_view text);  // "truncated" | "recursive"

struct OnlineOptions {
  OnlineVariant variant = OnlineVariant::Recursive;
  double eta = 1e-3;  // learning rate of eq. 10 (per sample, on normalized data)
  // Throws anemone::Error naming the invalid option.
  void validate() const;
};

class OnlineTrainer {
 public:
  // Starts from a zero filter state and zero sensitivities. Error when options are invalid.
  OnlineTrainer(DynamicNetwork& network, OnlineOptions options);

  // One sample: returns y(k) (n_y, normalized) computed before the update, then adapts to
  // `measured` y_d(k). Non-finite entries of `measured` are treated as missing: no update.
  Vector step(const ConstVectorRef& input, const ConstVectorRef& measured);
  // One sample without adaptation (free run; sensitivities still advance).
  Vector predict(const ConstVectorRef& input);
  // step() over a sequence (T x n_u inputs, T x n_y measured); returns the T x n_y predictions.
  Matrix run(const ConstMatrixRef& inputs, const ConstMatrixRef& measured);

  // Zero filter state and sensitivities (parameters are kept).
  void reset();

  // dy_j(k)/dv from the last step, for every output neuron j and the parameters of that neuron
  // only (n_y x parameter_count(), network layout, theta coordinates; zero elsewhere). For a
  // single-layer network in the recursive variant with eta = 0 this is the exact Jacobian.
  const Matrix& output_sensitivities() const { return output_sensitivities_; }
  std::int64_t steps() const { return steps_; }
  std::int64_t skipped_updates() const { return skipped_; }
  const OnlineOptions& options() const { return options_; }

 private:
  struct LayerState;
  Vector advance(const ConstVectorRef& input);
  void adapt(const ConstVectorRef& measured);

  DynamicNetwork& network_;
  OnlineOptions options_;
  std::vector<LayerState> layers_;
  Matrix output_sensitivities_;
  std::int64_t steps_ = 0;
  std::int64_t skipped_ = 0;

 public:
  ~OnlineTrainer();
  OnlineTrainer(const OnlineTrainer&) = delete;
  OnlineTrainer& operator=(const OnlineTrainer&) = delete;
};

}  // namespace anemone::analysis
