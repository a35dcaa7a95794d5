#pragma once
// The simulator's randomness: anemone::Random (schema/random.hpp), reproducible from a seed,
// bit for bit. Each purpose (plan variation, pilot, sensors, ...) draws from its own Random,
// derived from the mission seed and a fixed stream number, so that a change in one purpose does not
// shift the numbers drawn by another.
//
// Threading: one Random per thread; not thread-safe.

#include <cstdint>

#include "anemone/schema/random.hpp"

namespace anemone::sample_missions {

// Fixed stream numbers for derived_random (never renumber: it would change every mission).
enum class RandomStream : std::uint64_t {
  Plan = 1,         // setpoint times and values
  Pilot = 2,        // the pilot's hand on the surge stick
  Sensors = 3,      // depth and heading sensor noise
  Estimator = 4,    // noise of the autopilot's own state estimate
  Disturbance = 5,  // currents and tether forces
  Transport = 6,    // latency jitter of the telemetry link
};

using anemone::Random;

// The generator for one purpose of the mission with seed `seed`.
inline Random derived_random(std::uint64_t seed, RandomStream stream) {
  return Random::derived(seed, static_cast<std::uint64_t>(stream));
}

}  // namespace anemone::sample_missions
