#pragma once
// The project's one seeded generator: the engine's training runs (parameter initialization, the
// order of windows, synthetic data in tests and benchmarks) and the simulator's missions draw
// from it, so that a seed fixes the result bit for bit on a given build.
//
// std::mt19937_64's output sequence is fixed by the C++ standard, but std::normal_distribution
// and std::uniform_real_distribution are not (libstdc++ and libc++ differ, and the former caches
// a second value). So the conversions to doubles are written here: uniform() takes the top 53
// bits, normal() is Box-Muller without caching. They depend only on the engine's output, and the
// engine's state is the generator's whole state, so state() / set_state() resume exactly.
//
// Threading: not thread-safe; one generator per run or purpose, drawn from by one thread.

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace anemone {

class Random {
 public:
  explicit Random(std::uint64_t seed = 1);

  // A generator for one purpose (`stream`) of a run seeded `seed` (SplitMix64 finalizer of
  // both, so neighbouring seeds give unrelated streams).
  static Random derived(std::uint64_t seed, std::uint64_t stream);

  // Uniform in [0, 1) with 53 random bits.
  double uniform();
  // Uniform in [lo, hi).
  double uniform(double lo, double hi);
  // Standard normal, by the Box-Muller transform (one value per two uniforms, nothing cached).
  double normal();
  double normal(double mean, double stddev) { return mean + stddev * normal(); }
  // +1 or -1 with equal probability.
  double sign() { return uniform() < 0.5 ? -1.0 : 1.0; }
  // Uniform integer in [0, n), n > 0, by rejection (no modulo bias).
  std::uint64_t below(std::uint64_t n);
  // Fisher-Yates shuffle driven by below().
  template <typename T>
  void shuffle(std::vector<T>& values) {
    for (std::size_t i = values.size(); i > 1; --i) {
      const auto j = static_cast<std::size_t>(below(i));
      std::swap(values[i - 1], values[j]);
    }
  }

  // The engine's full state as text (std::mt19937_64's standard textual form, written with the
  // classic locale); set_state(state()) continues the same sequence. set_state throws
  // anemone::Error when the text is not a valid state.
  std::string state() const;
  void set_state(const std::string& text);

 private:
  std::mt19937_64 engine_;
};

}  // namespace anemone
