#include "anemone/schema/random.hpp"

#include <cmath>
#include <limits>
#include <locale>
#include <numbers>
#include <sstream>

#include "anemone/schema/error.hpp"

namespace anemone {

Random::Random(std::uint64_t seed) : engine_(seed) {}

namespace {

std::uint64_t mix(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace

Random Random::derived(std::uint64_t seed, std::uint64_t stream) {
  return Random(mix(seed ^ mix(stream * 0x9E3779B97F4A7C15ull)));
}

double Random::uniform() {
  // The top 53 bits of one 64-bit draw, scaled by 2^-53: exact, in [0, 1).
  return static_cast<double>(engine_() >> 11) * 0x1.0p-53;
}

double Random::uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

double Random::normal() {
  // 1 - uniform() is in (0, 1], so the logarithm is finite.
  const double u1 = 1.0 - uniform();
  const double u2 = uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

std::uint64_t Random::below(std::uint64_t n) {
  // Reject draws from the incomplete last block of size n so every residue is equally likely.
  const std::uint64_t limit =
      std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % n;
  std::uint64_t x = engine_();
  while (x >= limit) x = engine_();
  return x % n;
}

std::string Random::state() const {
  std::ostringstream out;
  out.imbue(std::locale::classic());
  out << engine_;
  return out.str();
}

void Random::set_state(const std::string& text) {
  std::istringstream in(text);
  in.imbue(std::locale::classic());
  std::mt19937_64 engine;
  in >> engine;
  if (in.fail())
    throw Error("random generator state is malformed (expected 312 unsigned integers)");
  engine_ = engine;
}

}  // namespace anemone
