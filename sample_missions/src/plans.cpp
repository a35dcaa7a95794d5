#include "anemone/sample_missions/plans.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::sample_missions {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;

double wrap360(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w < 0.0) w += 360.0;
  return w;
}

// Wraps an angle difference to (-pi, pi], so that turns take the short way.
double wrap_pi(double rad) {
  double w = std::remainder(rad, 2.0 * kPi);
  if (w <= -kPi) w += 2.0 * kPi;
  return w;
}

void sort(Schedule& s) {
  std::stable_sort(s.begin(), s.end(),
                   [](const Setpoint& a, const Setpoint& b) { return a.at_s < b.at_s; });
}

Plan transit_plan(std::uint64_t seed) {
  Random rng = derived_random(seed, RandomStream::Plan);
  Plan p;
  p.kind = PlanKind::Transit;
  p.seed = seed;
  p.depth_rate_mps = 0.25;
  p.turn_rate_dps = 12.0;
  p.surge_slew_nps = 40.0;
  p.hand_noise_n = 2.5;
  // Start just below the surface, pointing north-west, so that leg 1 crosses north (heading
  // wraps through 360 -> 0 and back on leg 2: the synchronizer's unwrapping gets exercised).
  const double h0 = 320.0 + rng.uniform(-15.0, 15.0);
  p.initial.depth = 0.3;
  p.initial.psi = h0 * kDegToRad;

  const double t_dive = 4.0 + rng.uniform(0.0, 3.0);
  const double d1 = 8.0 + rng.uniform(-1.0, 1.0);
  const double t_leg1 = t_dive + 28.0 + rng.uniform(-3.0, 3.0);
  const double h1 = wrap360(h0 + 55.0 + rng.uniform(-10.0, 10.0));
  const double s1 = 70.0 + rng.uniform(-8.0, 8.0);
  const double t_fix = t_leg1 + 32.0 + rng.uniform(-5.0, 5.0);
  const double h1_fix = wrap360(h1 + rng.uniform(-6.0, 6.0));
  const double d1_fix = d1 + rng.uniform(-0.5, 0.5);
  const double t_leg2 = t_leg1 + 65.0 + rng.uniform(-5.0, 5.0);
  const double h2 = wrap360(h1_fix - 70.0 + rng.uniform(-10.0, 10.0));
  const double d2 = d1 + 2.5 + rng.uniform(-0.5, 0.5);
  const double s2 = 60.0 + rng.uniform(-8.0, 8.0);
  const double t_slow = t_leg2 + 50.0 + rng.uniform(-5.0, 5.0);
  const double s_slow = 20.0 + rng.uniform(-4.0, 4.0);
  const double t_stop = t_slow + 12.0 + rng.uniform(-2.0, 2.0);
  p.duration_s = t_stop + 12.0 + rng.uniform(0.0, 4.0);

  p.depth_m = {{0.0, 0.3, "at the surface"},
               {t_dive, d1, "dive to transit depth"},
               {t_fix, d1_fix, "depth correction"},
               {t_leg2, d2, "descend for leg 2"}};
  p.heading_deg = {{0.0, h0, "initial heading"},
                   {t_leg1, h1, "turn onto leg 1"},
                   {t_fix, h1_fix, "course correction"},
                   {t_leg2, h2, "turn onto leg 2"}};
  p.surge_n = {{0.0, 0.0, "stick centred"},
               {t_leg1, s1, "surge along leg 1"},
               {t_leg2, s2, "surge along leg 2"},
               {t_slow, s_slow, "slow down near the operating area"},
               {t_stop, 0.0, "stop in the operating area"}};
  return p;
}

Plan approach_plan(std::uint64_t seed) {
  Random rng = derived_random(seed, RandomStream::Plan);
  Plan p;
  p.kind = PlanKind::Approach;
  p.seed = seed;
  p.depth_rate_mps = 0.15;
  p.turn_rate_dps = 6.0;
  p.surge_slew_nps = 25.0;
  p.hand_noise_n = 1.5;
  const double d0 = 10.0 + rng.uniform(-1.0, 1.0);
  const double h0 = 200.0 + rng.uniform(-20.0, 20.0);
  p.initial.depth = d0;
  p.initial.psi = h0 * kDegToRad;

  const double t_go = 3.0 + rng.uniform(0.0, 2.0);
  const double s_go = 28.0 + rng.uniform(-4.0, 4.0);
  const double t_slow = 120.0 + rng.uniform(-5.0, 5.0);
  const double s_slow = 14.0 + rng.uniform(-2.0, 2.0);
  const double t_brake = t_slow + 15.0 + rng.uniform(-2.0, 2.0);
  const double s_brake = -35.0 + rng.uniform(-5.0, 5.0);
  const double t_stop = t_brake + 2.5 + rng.uniform(0.0, 1.0);
  p.duration_s = t_stop + 15.0 + rng.uniform(0.0, 5.0);

  p.surge_n = {{0.0, 0.0, "holding station"},
               {t_go, s_go, "slow approach"},
               {t_slow, s_slow, "creep toward the structure"},
               {t_brake, s_brake, "reverse thrust to brake"},
               {t_stop, 0.0, "stop at the structure"}};
  p.depth_m = {{0.0, d0, "approach depth"},
               {30.0 + rng.uniform(-3.0, 3.0), d0 + 1.5 + rng.uniform(-0.3, 0.3),
                "down along the structure"},
               {72.0 + rng.uniform(-5.0, 5.0), d0 + 0.7 + rng.uniform(-0.2, 0.2),
                "up to the inspection point"},
               {102.0 + rng.uniform(-5.0, 5.0), d0 + 1.1 + rng.uniform(-0.2, 0.2),
                "settle at the inspection depth"}};
  // The pilot lines the vehicle up with the structure: small corrections every 12-22 s.
  p.heading_deg = {{0.0, h0, "initial heading"}};
  double h = h0;
  for (double t = 10.0 + rng.uniform(0.0, 4.0); t < t_brake; t += rng.uniform(12.0, 22.0)) {
    h = wrap360(h + rng.sign() * rng.uniform(2.0, 8.0));
    p.heading_deg.push_back({t, h, "heading correction"});
  }
  sort(p.depth_m);
  return p;
}

// The speed at which a thrust `force` balances linear + quadratic damping (the steady state of
// the model's equations with the thrust held): d v + q |v| v = force.
double steady_speed(double linear, double quadratic, double force) {
  const double f = std::abs(force);
  const double v = quadratic > 0.0 ? (-linear + std::sqrt(linear * linear + 4.0 * quadratic * f)) /
                                         (2.0 * quadratic)
                                   : f / linear;
  return std::copysign(v, force);
}

double log_uniform(Random& rng, double lo, double hi) {
  return lo * std::exp(rng.uniform() * std::log(hi / lo));
}

// One APRBS: levels of log-uniform magnitude in [min_level, max_level] with a random sign (zero
// with zero_probability), each held for a log-uniform dwell in [min_dwell_s, max_dwell_s].
struct Aprbs {
  double min_level = 0.0;
  double max_level = 0.0;
  double zero_probability = 0.1;
  double min_dwell_s = 1.0;
  double max_dwell_s = 10.0;
};

// The nominal position an axis integrates (depth from heave, heading from yaw): the speed a
// level settles at, and the band the sequence keeps that position in.
struct Integrator {
  double (*speed)(const RovParameters&, double level);
  double lo = 0.0;  // relative to the start
  double hi = 0.0;
};

double heave_speed(const RovParameters& v, double offset) {
  return steady_speed(v.damping_w, v.quadratic_w, offset);
}
double yaw_speed(const RovParameters& v, double level) {
  return steady_speed(v.damping_r, v.quadratic_r, level);
}

// Draws the sequence over [0, duration_s). With an integrator, a step whose nominal end position
// leaves the band is turned toward the side with more room and shortened to fit it: the
// design is open loop (the model's steady states, no measurement), the band a property of the
// plan.
Schedule draw_aprbs(Random& rng, const Aprbs& a, double duration_s, const RovParameters& vehicle,
                    const Integrator* integrator, const char* note) {
  Schedule out;
  double position = 0.0;
  for (double t = 0.0; t < duration_s;) {
    // Four draws per step whatever is used, so that one choice does not shift the others.
    double dwell = log_uniform(rng, a.min_dwell_s, a.max_dwell_s);
    const bool zero = rng.uniform() < a.zero_probability;
    const double sign = rng.sign();
    double level = zero ? 0.0 : sign * log_uniform(rng, a.min_level, a.max_level);
    if (integrator) {
      double v = integrator->speed(vehicle, level);
      const double end = position + v * dwell;
      if (end > integrator->hi || end < integrator->lo) {
        const bool up = integrator->hi - position >= position - integrator->lo;
        if ((v > 0.0) != up) {
          level = -level;
          v = -v;
        }
        const double room = up ? integrator->hi - position : position - integrator->lo;
        dwell = std::min(dwell, room / std::abs(v));
      }
      position += v * dwell;
    }
    out.push_back({t, level, note});
    t += dwell;
  }
  return out;
}

}  // namespace

std::string_view to_string(PlanKind kind) {
  switch (kind) {
    case PlanKind::Transit:
      return "transit";
    case PlanKind::Approach:
      return "approach";
    case PlanKind::Sysid:
      return "sysid";
  }
  return "transit";
}

PlanKind parse_plan(std::string_view text) {
  if (text == "transit") return PlanKind::Transit;
  if (text == "approach") return PlanKind::Approach;
  if (text == "sysid") return PlanKind::Sysid;
  throw Error("unknown plan '" + std::string(text) +
              "': expected 'transit', 'approach' or 'sysid'");
}

double value_at(const Schedule& schedule, double time_s) {
  if (schedule.empty()) return 0.0;
  // The last entry whose start is not after time_s.
  auto it = std::upper_bound(schedule.begin(), schedule.end(), time_s,
                             [](double t, const Setpoint& s) { return t < s.at_s; });
  if (it == schedule.begin()) return schedule.front().value;
  return std::prev(it)->value;
}

Plan make_plan(PlanKind kind, std::uint64_t seed) {
  switch (kind) {
    case PlanKind::Transit:
      return transit_plan(seed);
    case PlanKind::Approach:
      return approach_plan(seed);
    case PlanKind::Sysid:
      break;
  }
  throw Error("the sysid plan has no setpoints (make_sysid_plan gives its sequences)");
}

SysidPlan make_sysid_plan(std::uint64_t seed, const RovParameters& vehicle) {
  Random rng = derived_random(seed, RandomStream::Plan);
  SysidPlan p;
  p.seed = seed;
  const double d0 = 11.0 + rng.uniform(-1.0, 1.0);
  p.initial.depth = d0;
  p.initial.psi = rng.uniform(0.0, 360.0) * kDegToRad;
  // Surge does not reach the logged outputs (the model is decoupled); it is excited so that
  // tau_x varies independently of the other commands, as in a real trial.
  p.surge_n =
      draw_aprbs(rng, {5.0, 90.0, 0.1, 1.0, 10.0}, p.duration_s, vehicle, nullptr, "surge step");
  const Integrator depth{heave_speed, p.nominal_min_m - d0, p.nominal_max_m - d0};
  p.heave_n = draw_aprbs(rng, {2.0, 35.0, 0.1, 0.5, 10.0}, p.duration_s, vehicle, &depth,
                         "heave step around the trim");
  const Integrator heading{yaw_speed, -2.0 * kPi, 2.0 * kPi};
  p.yaw_nm =
      draw_aprbs(rng, {0.05, 1.2, 0.1, 0.3, 6.0}, p.duration_s, vehicle, &heading, "yaw step");
  // The trial ends trimmed: a longer --duration holds no thrust but the trim.
  for (Schedule* s : {&p.surge_n, &p.heave_n, &p.yaw_nm}) {
    s->push_back({p.duration_s, 0.0, "end of the trial"});
  }
  return p;
}

DepthAutopilot::DepthAutopilot(const RovParameters& vehicle, const ControllerGains& gains,
                               double depth_m)
    : kp_(gains.depth_kp),
      ki_(gains.depth_ki),
      kd_(gains.depth_kd),
      integral_limit_(gains.depth_integral_limit_n),
      max_tau_z_(vehicle.max_tau_z_n),
      reference_(depth_m),
      // The vehicle is trimmed when the autopilot takes over: the integrator carries the trim.
      integral_(std::clamp(vehicle.buoyancy_n, -integral_limit_, integral_limit_)) {}

double DepthAutopilot::command(double target_m, double rate_mps, const RovState& estimate,
                               double dt_s) {
  const double max_dz = rate_mps * dt_s;
  const double dz = std::clamp(target_m - reference_, -max_dz, max_dz);
  reference_ += dz;
  const double w_ref = dz / dt_s;
  const double e_depth = reference_ - estimate.depth;
  const double integral_next =
      std::clamp(integral_ + ki_ * e_depth * dt_s, -integral_limit_, integral_limit_);
  const double tau_z_free = kp_ * e_depth + kd_ * (w_ref - estimate.w);
  // Conditional integration: no wind-up while the vertical thrusters are saturated.
  if (std::abs(tau_z_free + integral_next) <= max_tau_z_) integral_ = integral_next;
  return tau_z_free + integral_;
}

PlanPilot::PlanPilot(Plan plan, const RovParameters& vehicle, const ControllerGains& gains)
    : plan_(std::move(plan)),
      vehicle_(vehicle),
      gains_(gains),
      hand_(derived_random(plan_.seed, RandomStream::Pilot)),
      depth_(vehicle_, gains_, plan_.initial.depth) {
  heading_ref_ = plan_.initial.psi;
  stick_ = value_at(plan_.surge_n, 0.0);
}

Thrust PlanPilot::command(const Observation& obs, double dt_s) {
  const double t = obs.time_s;
  const RovState& x = obs.estimate;
  Thrust out;
  out.tau_z = depth_.command(value_at(plan_.depth_m, t), plan_.depth_rate_mps, x, dt_s);

  // Heading: rate-limited reference turning the short way, PD on the yaw rate.
  const double heading_target = value_at(plan_.heading_deg, t) * kDegToRad;
  const double max_dpsi = plan_.turn_rate_dps * kDegToRad * dt_s;
  const double dpsi = std::clamp(wrap_pi(heading_target - heading_ref_), -max_dpsi, max_dpsi);
  heading_ref_ += dpsi;
  const double r_ref = dpsi / dt_s;
  out.tau_n = gains_.heading_kp * wrap_pi(heading_ref_ - x.psi) + gains_.heading_kd * (r_ref - x.r);

  // Surge: the pilot's stick, slewed toward the target, plus the hand's slow wander.
  const double surge_target = value_at(plan_.surge_n, t);
  const double max_ds = plan_.surge_slew_nps * dt_s;
  stick_ += std::clamp(surge_target - stick_, -max_ds, max_ds);
  if (surge_target == 0.0 && stick_ == 0.0) {
    hand_offset_ = 0.0;  // hand off the stick: exactly zero thrust
    out.tau_x = 0.0;
  } else {
    const double a = std::exp(-dt_s / plan_.hand_time_constant_s);
    hand_offset_ = a * hand_offset_ + plan_.hand_noise_n * std::sqrt(1.0 - a * a) * hand_.normal();
    out.tau_x = stick_ + hand_offset_;
  }

  out.tau_x = std::clamp(out.tau_x, -vehicle_.max_tau_x_n, vehicle_.max_tau_x_n);
  out.tau_z = std::clamp(out.tau_z, -vehicle_.max_tau_z_n, vehicle_.max_tau_z_n);
  out.tau_n = std::clamp(out.tau_n, -vehicle_.max_tau_n_nm, vehicle_.max_tau_n_nm);
  return out;
}

std::vector<logger::AxisControl> PlanPilot::axis_control() const {
  using logger::ControlMode;
  return {{"surge", ControlMode::Pilot, "the pilot's stick"},
          {"depth", ControlMode::Autopilot, "depth PID"},
          {"heading", ControlMode::Autopilot, "heading PD"}};
}

SysidPilot::SysidPilot(SysidPlan plan, const RovParameters& vehicle, const ControllerGains& gains)
    : plan_(std::move(plan)), vehicle_(vehicle), gains_(gains) {}

Thrust SysidPilot::command(const Observation& obs, double dt_s) {
  const double t = obs.time_s;
  const double depth = obs.estimate.depth;
  Thrust out;
  out.tau_x = value_at(plan_.surge_n, t);
  out.tau_n = value_at(plan_.yaw_nm, t);
  if (!override_ && (depth < plan_.depth_min_m || depth > plan_.depth_max_m)) {
    recovery_depth_m_ = depth < plan_.depth_min_m ? plan_.depth_min_m + plan_.recovery_margin_m
                                                  : plan_.depth_max_m - plan_.recovery_margin_m;
    override_.emplace(vehicle_, gains_, depth);
    ++overrides_;
  }
  if (override_) {
    out.tau_z = override_->command(recovery_depth_m_, plan_.recovery_rate_mps, obs.estimate, dt_s);
    override_s_ += dt_s;
    // Hand back once the reference has arrived and the vehicle with it.
    constexpr double kArrivedM = 0.25;
    if (std::abs(override_->reference() - recovery_depth_m_) < 1e-9 &&
        std::abs(depth - recovery_depth_m_) < kArrivedM) {
      override_.reset();
    }
  } else {
    out.tau_z = vehicle_.buoyancy_n + value_at(plan_.heave_n, t);
  }
  out.tau_x = std::clamp(out.tau_x, -vehicle_.max_tau_x_n, vehicle_.max_tau_x_n);
  out.tau_z = std::clamp(out.tau_z, -vehicle_.max_tau_z_n, vehicle_.max_tau_z_n);
  out.tau_n = std::clamp(out.tau_n, -vehicle_.max_tau_n_nm, vehicle_.max_tau_n_nm);
  return out;
}

std::vector<logger::AxisControl> SysidPilot::axis_control() const {
  using logger::ControlMode;
  const std::string band =
      format_double(plan_.depth_min_m) + "-" + format_double(plan_.depth_max_m) + " m";
  std::string depth_note = "APRBS around the buoyancy trim; the depth autopilot outside " + band;
  depth_note += overrides_ == 0 ? ": never"
                                : ": " + std::to_string(overrides_) + " times, " +
                                      format_fixed(override_s_, 1) + " s closed loop";
  return {{"surge", ControlMode::OpenLoop, "APRBS"},
          {"depth", ControlMode::OpenLoop, depth_note},
          {"heading", ControlMode::OpenLoop, "APRBS"}};
}

std::unique_ptr<Pilot> make_pilot(PlanKind kind, std::uint64_t seed, const RovParameters& vehicle) {
  if (kind == PlanKind::Sysid) {
    return std::make_unique<SysidPilot>(make_sysid_plan(seed, vehicle), vehicle);
  }
  return std::make_unique<PlanPilot>(make_plan(kind, seed), vehicle);
}

}  // namespace anemone::sample_missions
