#include "anemone/analysis/workload.hpp"

#include <cmath>

#include "anemone/analysis/random.hpp"

namespace anemone::analysis {

Sequence synthetic_sequence(Index samples, std::uint64_t seed) {
  Random random(seed);
  Sequence s{Matrix(samples, 3), Matrix(samples, 2)};
  const double a = 0.95, gain = std::sqrt(1.0 - a * a);
  double u[3] = {0, 0, 0}, z1 = 0, z1_1 = 0, z2 = 0;
  for (Index k = 0; k < samples; ++k) {
    // The states use u(k-1): update them before drawing u(k).
    const double z1_new = 1.6 * z1 - 0.68 * z1_1 + 0.08 * std::tanh(u[0] + 0.5 * u[2]);
    z2 = 0.9 * z2 + 0.1 * (u[1] - 0.3 * u[0] * u[0]);
    z1_1 = z1;
    z1 = z1_new;
    for (int i = 0; i < 3; ++i) {
      u[i] = a * u[i] + gain * random.normal();
      s.inputs(k, i) = u[i];
    }
    s.outputs(k, 0) = z1 + 0.01 * random.normal();
    s.outputs(k, 1) = std::tanh(z2) + 0.1 * z1 + 0.01 * random.normal();
  }
  return s;
}

double flops_per_step(const NetworkSpec& spec) {
  double flops = 0;
  int m = spec.inputs;
  for (std::size_t l = 0; l < spec.layers.size() + spec.bypass.size(); ++l) {
    const bool bypass = l >= spec.layers.size();
    const LayerSpec& layer = bypass ? spec.bypass[l - spec.layers.size()] : spec.layers[l];
    if (l == spec.layers.size()) m = spec.inputs;
    const int inputs = layer.single_input ? 1 : m;
    const double per_neuron = 2.0 * inputs + 2.0 * (layer.Q + 1) + 2.0 * layer.P + 1.0 +
                              (layer.activation == Activation::Tanh ? 1.0 : 0.0);
    flops += per_neuron * layer.neurons;
    m = layer.neurons;
  }
  return flops;
}

}  // namespace anemone::analysis
