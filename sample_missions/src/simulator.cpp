#include "anemone/sample_missions/simulator.hpp"

#include <cmath>
#include <limits>
#include <numbers>

#include "anemone/sample_missions/random.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::sample_missions {

namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr std::int64_t kNsPerSecond = 1'000'000'000;
constexpr double kMaxDurationS = 86400.0;

// Rounds to the nearest multiple of `step`. When 1/step is an integer (0.1, 0.5, 0.01) the
// division by that integer gives the double nearest to k/10 etc., so that "0.3" is written as
// 0.3 and not 0.30000000000000004.
double quantize(double value, double step) {
  double q = value;
  if (step > 0.0) {
    const double inverse = std::round(1.0 / step);
    q = inverse >= 1.0 && std::abs(inverse * step - 1.0) < 1e-12
            ? std::round(value * inverse) / inverse
            : std::round(value / step) * step;
  }
  // -0.0 + 0.0 is +0.0: no "-0" in the files (an importer's raw * scale + offset would turn it
  // into +0 and the round trip would no longer be exact).
  return q + 0.0;
}

double wrap360(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w < 0.0) w += 360.0;
  return w;
}

// One Ornstein-Uhlenbeck force per axis, exact discretization over the control period.
struct Disturbance {
  Disturbance(const DisturbanceOptions& o, std::uint64_t seed, double dt_s)
      : options(o), rng(derived_random(seed, RandomStream::Disturbance)) {
    a = o.time_constant_s > 0 ? std::exp(-dt_s / o.time_constant_s) : 0.0;
    b = std::sqrt(1.0 - a * a);
    // Start from the stationary distribution: no transient at t = 0.
    value = {o.surge_n * rng.normal(), o.heave_n * rng.normal(), o.yaw_nm * rng.normal()};
  }
  void advance() {
    value.tau_x = a * value.tau_x + options.surge_n * b * rng.normal();
    value.tau_z = a * value.tau_z + options.heave_n * b * rng.normal();
    value.tau_n = a * value.tau_n + options.yaw_nm * b * rng.normal();
  }
  DisturbanceOptions options;
  Random rng;
  double a = 0.0, b = 0.0;
  Thrust value;
};

void require(bool ok, const std::string& message) {
  if (!ok) throw Error("simulation options: " + message);
}

}  // namespace

void SimulationOptions::validate() const {
  require(integration_hz > 0 && control_hz > 0 && heading_hz > 0 && depth_hz > 0,
          "every rate must be positive");
  require(kNsPerSecond % integration_hz == 0,
          "integration_hz must divide 1e9 (whole nanoseconds per step), got " +
              std::to_string(integration_hz));
  for (auto [name, hz] : {std::pair{"control_hz", control_hz}, std::pair{"heading_hz", heading_hz},
                          std::pair{"depth_hz", depth_hz}}) {
    require(integration_hz % hz == 0, std::string(name) + " = " + std::to_string(hz) +
                                          " is not a whole number of integration steps at " +
                                          std::to_string(integration_hz) + " Hz");
  }
  require(heading_hz % depth_hz == 0,
          "heading_hz must be a multiple of depth_hz (depth readings ride on heading rows)");
  // The mission is built in memory (about 150 bytes per second of samples and state): a day
  // bounds it, so that a typo (1e7) fails instead of exhausting the machine's memory.
  require(!duration_s || (std::isfinite(*duration_s) && *duration_s > 0.0),
          "the duration must be positive");
  require(!duration_s || *duration_s <= kMaxDurationS,
          "the duration must be at most 86400 s (a day of simulated mission)");
  const auto& s = sensors;
  for (double v : {s.depth_noise_m, s.heading_noise_deg, s.depth_resolution_m,
                   s.heading_resolution_deg, s.control_resolution, s.estimate_depth_noise_m,
                   s.estimate_heave_noise_mps, s.estimate_heading_noise_deg,
                   s.estimate_yaw_rate_noise_dps, s.estimate_surge_noise_mps, disturbance.surge_n,
                   disturbance.heave_n, disturbance.yaw_nm, disturbance.time_constant_s}) {
    require(std::isfinite(v) && v >= 0.0, "noise levels and resolutions must be >= 0");
  }
  require(std::isfinite(s.latency_s) && std::isfinite(s.jitter_s) && s.jitter_s >= 0.0 &&
              s.jitter_s < s.latency_s,
          "the jitter must be >= 0 and smaller than the latency (receive after source time)");
  vehicle.validate();
}

std::int64_t default_start_ns(PlanKind kind) {
  switch (kind) {
    case PlanKind::Transit:
      return 1669909208LL * kNsPerSecond;
    case PlanKind::Approach:
      return 1669911900LL * kNsPerSecond;
    case PlanKind::Sysid:
      return 1669905000LL * kNsPerSecond;
  }
  return 1669909208LL * kNsPerSecond;
}

logger::StreamSpec control_stream_spec() {
  using logger::ChannelSpec;
  using logger::Role;
  return {"control",
          "simulator",
          true,
          {ChannelSpec{"tau_x", Role::Control, "N", std::nullopt, false},
           ChannelSpec{"tau_z", Role::Control, "N", std::nullopt, false},
           ChannelSpec{"tau_N", Role::Control, "N m", std::nullopt, false}}};
}

logger::StreamSpec state_stream_spec() {
  using logger::ChannelSpec;
  using logger::Role;
  return {"state",
          "simulator",
          true,
          {ChannelSpec{"depth", Role::State, "m", 0.1, false},
           ChannelSpec{"heading", Role::State, "deg", 0.5, true}}};
}

SimulatedMission simulate(Pilot& pilot, const SimulationOptions& options) {
  options.validate();
  const RovModel model(options.vehicle);
  const SensorOptions& so = options.sensors;

  const double duration = options.duration_s.value_or(pilot.duration_s());
  const std::int64_t step_ns = kNsPerSecond / options.integration_hz;
  const double dt = 1.0 / options.integration_hz;
  const int per_control = options.integration_hz / options.control_hz;
  const int per_heading = options.integration_hz / options.heading_hz;
  const int per_depth = options.integration_hz / options.depth_hz;
  // Samples at t = n dt for n in [0, steps): the mission covers [0, duration).
  const auto steps = static_cast<std::int64_t>(std::ceil(duration * options.integration_hz - 1e-9));

  SimulatedMission out;
  out.plan = "custom";
  out.seed = options.seed;
  out.duration_s = static_cast<double>(steps) * dt;
  out.start_ns = options.start_ns.value_or(default_start_ns(PlanKind::Transit));
  out.control.channels = 3;
  out.state.channels = 2;

  // The salt is spread over all bits before mixing; Random::derived's finalizer does the rest.
  const std::uint64_t noise_seed = options.seed ^ (options.noise_salt * 0xD1B54A32D192ED03ull);
  Random sensors = derived_random(noise_seed, RandomStream::Sensors);
  Random estimator = derived_random(noise_seed, RandomStream::Estimator);
  Random transport = derived_random(noise_seed, RandomStream::Transport);
  const double control_dt = 1.0 / options.control_hz;
  Disturbance disturbance(options.disturbance, noise_seed, control_dt);

  auto receive_ns = [&](std::int64_t src) {
    const double delay = so.latency_s + transport.uniform(-so.jitter_s, so.jitter_s);
    return src + std::llround(delay * 1e6) * 1000;  // whole microseconds
  };

  RovState x = pilot.initial_state();
  Thrust applied;
  std::int64_t control_seq = 0;
  std::int64_t state_seq = 0;
  for (std::int64_t n = 0; n < steps; ++n) {
    const std::int64_t src = out.start_ns + n * step_ns;
    const double t = static_cast<double>(n) * dt;
    if (n % per_control == 0) {
      if (n > 0) disturbance.advance();
      Observation obs;
      obs.time_s = t;
      obs.estimate = x;
      obs.estimate.depth += so.estimate_depth_noise_m * estimator.normal();
      obs.estimate.w += so.estimate_heave_noise_mps * estimator.normal();
      obs.estimate.psi += so.estimate_heading_noise_deg * kDegToRad * estimator.normal();
      obs.estimate.r += so.estimate_yaw_rate_noise_dps * kDegToRad * estimator.normal();
      obs.estimate.u += so.estimate_surge_noise_mps * estimator.normal();
      const Thrust wanted = model.saturate(pilot.command(obs, control_dt));
      // Quantized after saturation; the limits are whole multiples of the resolution, so the
      // quantized command stays within them.
      applied = model.saturate({quantize(wanted.tau_x, so.control_resolution),
                                quantize(wanted.tau_z, so.control_resolution),
                                quantize(wanted.tau_n, so.control_resolution)});
      const double row[3] = {applied.tau_x, applied.tau_z, applied.tau_n};
      out.control.add(receive_ns(src), src, control_seq++, row);
      out.truth.push_back({t, x, applied, disturbance.value});
    }
    if (n % per_heading == 0) {
      const double heading =
          wrap360(quantize(wrap360(x.psi * kRadToDeg + so.heading_noise_deg * sensors.normal()),
                           so.heading_resolution_deg));
      double depth = std::numeric_limits<double>::quiet_NaN();
      if (n % per_depth == 0) {
        depth = quantize(x.depth + so.depth_noise_m * sensors.normal(), so.depth_resolution_m);
      }
      const double row[2] = {depth, heading};
      out.state.add(receive_ns(src), src, state_seq++, row);
    }
    model.step(x, applied, dt, disturbance.value);
  }
  out.axis_control = pilot.axis_control();
  return out;
}

SimulatedMission simulate_plan(PlanKind kind, const SimulationOptions& options) {
  options.vehicle.validate();
  auto pilot = make_pilot(kind, options.seed, options.vehicle);
  SimulationOptions o = options;
  if (!o.start_ns) o.start_ns = default_start_ns(kind);
  // Never renumber (it would change every committed mission).
  o.noise_salt = kind == PlanKind::Transit ? 1 : kind == PlanKind::Approach ? 2 : 3;
  SimulatedMission m = simulate(*pilot, o);
  m.plan = std::string(to_string(kind));
  return m;
}

}  // namespace anemone::sample_missions
