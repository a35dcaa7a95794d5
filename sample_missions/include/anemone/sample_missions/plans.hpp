#pragma once
// The sample plans and the pilots that fly them: two tasks flown by an autopilot (transit,
// approach) and an open-loop identification trial (sysid).
//
// Like the paper's experiments (figures 5 to 10): `transit` moves the vehicle to an operating
// area (dive from the surface, turn onto a first leg across north, surge, a mid-leg correction,
// a second leg deeper, slow down, stop) and `approach` approaches an underwater structure
// (already at depth, slow surge, small heading corrections every 12-22 s, a few depth changes
// along the structure, a short reverse thrust to brake, then station keeping).
//
// A plan is three piecewise-constant setpoint schedules (depth, heading, surge thrust). The
// numbers vary with the seed (times by a few seconds, depths by up to a metre, headings by up
// to 20 deg, thrusts by about 10 %), like different pilots flying the same task.
//
// PlanPilot turns a plan into thrust commands, once per control period:
// - depth: a rate-limited reference (0.25 m/s transit, 0.15 m/s approach) tracked by a PID with
//   the derivative on the heave speed, its integrator started at the buoyancy trim (the
//   autopilot was already holding depth) and clamped against wind-up;
// - heading: a rate-limited reference turning the short way, tracked by a PD on the yaw rate;
// - surge: the pilot's stick, slewed toward the target thrust, plus a slow random variation of
//   the pilot's hand (an Ornstein-Uhlenbeck process) while the stick is off centre; a centred
//   stick gives exactly 0.
// Every random choice comes from Random streams derived from the plan's seed.
//
// `sysid` is an identification trial: SysidPilot commands surge, heave and yaw in open loop,
// each through its own amplitude-modulated pseudo-random binary sequence (APRBS: random levels
// held for random dwell times spread over several time scales), drawn from the seed before the
// mission starts. The commands are independent of the state, so that a model can learn the
// vehicle's response from them; an autopilot's commands would mirror the disturbances it
// cancels (closed-loop data). The one exception is a depth safety band: outside it the depth
// autopilot takes over until the vehicle is back inside (SysidPlan).
//
// Threading: a Pilot is used by one thread.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/logger/store.hpp"
#include "anemone/sample_missions/random.hpp"
#include "anemone/sample_missions/rov_model.hpp"

namespace anemone::sample_missions {

enum class PlanKind { Transit, Approach, Sysid };
std::string_view to_string(PlanKind kind);
// "transit", "approach" or "sysid"; throws anemone::Error naming them otherwise.
PlanKind parse_plan(std::string_view text);

// A setpoint in effect from `at_s` (seconds since the start of the mission) until the next one.
struct Setpoint {
  double at_s = 0.0;
  double value = 0.0;
  std::string note;  // what the pilot does ("dive", "turn onto leg 1", ...)
};

// Sorted by at_s, the first at 0. value_at() before the first entry is the first value.
using Schedule = std::vector<Setpoint>;
double value_at(const Schedule& schedule, double time_s);

struct Plan {
  PlanKind kind = PlanKind::Transit;
  std::uint64_t seed = 0;
  double duration_s = 0.0;       // nominal length of the mission
  RovState initial;              // state at t = 0 (heading in radians)
  Schedule depth_m;              // depth setpoints [m]
  Schedule heading_deg;          // heading setpoints [deg, 0..360)
  Schedule surge_n;              // surge thrust the pilot aims for [N]
  double depth_rate_mps = 0.25;  // reference rate limits
  double turn_rate_dps = 12.0;
  double surge_slew_nps = 40.0;  // how fast the pilot moves the stick [N/s]
  double hand_noise_n = 2.0;     // std of the pilot's hand variation [N]
  double hand_time_constant_s = 3.0;
};

// The setpoint plan of `kind` (Transit or Approach; Sysid has no setpoints: make_sysid_plan)
// for `seed` (deterministic). Throws anemone::Error for Sysid.
Plan make_plan(PlanKind kind, std::uint64_t seed);

// The identification trial: three open-loop thrust sequences and the depth safety band.
//
// Each sequence is an APRBS: a level held for a dwell time, then the next, log-uniform
// magnitudes with a random sign (or zero, about one step in ten), log-uniform dwell times.
// Levels and dwell ranges (README "The plans"):
// - surge tau_x: |tau_x| in [5, 90] N, dwell 1 to 10 s (time constant 0.1 to 1.5 s: each
//   step settles);
// - heave: tau_z = B_net + offset, |offset| in [2, 35] N, dwell 0.5 to 10 s. The sequence is
//   designed around the buoyancy trim: while drawing it, the depth the model predicts (steady
//   heave speed times dwell) is kept within [nominal_min_m, nominal_max_m] by flipping a step's
//   sign or shortening it, so that the vehicle moves between depths without drifting away and
//   only the unmodelled disturbance can carry it to the safety band;
// - yaw tau_N: |level| in [0.05, 1.2] N m (10 to 51 deg/s; the autopilot of the other plans
//   uses up to 0.9 N m), dwell 0.3 to 6 s, the predicted unwrapped heading kept within
//   +-360 deg of the start (every heading is visited). The yaw disturbance, as strong as the
//   small levels, still carries the real heading further: a free yaw axis wanders.
// All levels are far inside the thruster limits (RovParameters), which the tests check.
struct SysidPlan {
  std::uint64_t seed = 0;
  double duration_s = 400.0;
  RovState initial;            // at rest; depth in the middle of the band, heading from the seed
  Schedule surge_n;            // tau_x [N]
  Schedule heave_n;            // tau_z - B_net [N]: 0 is the buoyancy trim
  Schedule yaw_nm;             // tau_N [N m]
  double nominal_min_m = 7.0;  // the heave sequence's design band
  double nominal_max_m = 15.0;
  // Safety band: when the autopilot's depth estimate leaves [depth_min_m, depth_max_m], the depth
  // autopilot (ControllerGains, recovery_rate_mps) takes tau_z and brings the vehicle back to
  // recovery_margin_m inside the band, then hands back to the sequence (closed loop meanwhile;
  // surge and yaw stay open loop).
  double depth_min_m = 2.0;
  double depth_max_m = 20.0;
  double recovery_margin_m = 2.0;
  double recovery_rate_mps = 0.25;
};

// The sysid plan for `seed` (deterministic), its heave sequence designed with `vehicle`'s
// buoyancy and damping.
SysidPlan make_sysid_plan(std::uint64_t seed,
                          const RovParameters& vehicle = RovParameters::bluerov2_heavy());

// What the autopilot knows: its own state estimate at the time of the command.
struct Observation {
  double time_s = 0.0;
  RovState estimate;
};

// Anything that produces thrust commands: the plans below, or a test's constant thrust.
class Pilot {
 public:
  virtual ~Pilot() = default;
  // The vehicle's state when the mission starts.
  virtual RovState initial_state() const = 0;
  // The nominal mission length [s]; commands after it hold the last setpoints.
  virtual double duration_s() const = 0;
  // The command for the control period starting at obs.time_s, lasting dt_s. Called once per
  // period, in time order. The simulator saturates and quantizes what is returned.
  virtual Thrust command(const Observation& obs, double dt_s) = 0;
  // How each axis was commanded so far (surge, depth, heading), for the mission's record;
  // empty when the pilot does not say.
  virtual std::vector<logger::AxisControl> axis_control() const { return {}; }
};

struct ControllerGains {
  double depth_kp = 80.0;  // [N/m]
  double depth_ki = 8.0;   // [N/(m s)]
  double depth_kd = 60.0;  // [N s/m], on (w_ref - w)
  double depth_integral_limit_n = 40.0;
  double heading_kp = 8.0;  // [N m/rad]
  double heading_kd = 4.0;  // [N m s/rad], on (r_ref - r)
};

// The depth autopilot both pilots use: a rate-limited reference tracked by a PID with the
// derivative on the heave speed, its integrator started at the buoyancy trim (the vehicle is
// trimmed when it takes over) and clamped, no integration while the thrusters saturate.
class DepthAutopilot {
 public:
  DepthAutopilot(const RovParameters& vehicle, const ControllerGains& gains, double depth_m);
  // tau_z [N, unsaturated] for the period of dt_s, the reference moving toward target_m at
  // most rate_mps.
  double command(double target_m, double rate_mps, const RovState& estimate, double dt_s);
  double reference() const { return reference_; }

 private:
  double kp_, ki_, kd_, integral_limit_, max_tau_z_;
  double reference_;
  double integral_;
};

// Flies a Plan with the autopilot described at the top of this file.
class PlanPilot : public Pilot {
 public:
  PlanPilot(Plan plan, const RovParameters& vehicle, const ControllerGains& gains = {});

  RovState initial_state() const override { return plan_.initial; }
  double duration_s() const override { return plan_.duration_s; }
  Thrust command(const Observation& obs, double dt_s) override;

  // Depth and heading under the autopilot, surge by the pilot's stick.
  std::vector<logger::AxisControl> axis_control() const override;

  const Plan& plan() const { return plan_; }
  // The references after the last command: depth [m] and heading [rad, unwrapped].
  double depth_reference() const { return depth_.reference(); }
  double heading_reference() const { return heading_ref_; }

 private:
  Plan plan_;
  RovParameters vehicle_;
  ControllerGains gains_;
  Random hand_;
  DepthAutopilot depth_;
  double heading_ref_ = 0.0;
  double stick_ = 0.0;
  double hand_offset_ = 0.0;
};

// Flies a SysidPlan: the sequences' levels as commanded, except tau_z while the safety band's
// override is active.
class SysidPilot : public Pilot {
 public:
  SysidPilot(SysidPlan plan, const RovParameters& vehicle, const ControllerGains& gains = {});

  RovState initial_state() const override { return plan_.initial; }
  double duration_s() const override { return plan_.duration_s; }
  Thrust command(const Observation& obs, double dt_s) override;
  // All three open loop; the depth note gives the band and the time under the override.
  std::vector<logger::AxisControl> axis_control() const override;

  const SysidPlan& plan() const { return plan_; }
  // Whether the last command's tau_z came from the safety override.
  bool overriding() const { return override_.has_value(); }
  // Times the override took over, and the seconds it held tau_z, so far.
  int overrides() const { return overrides_; }
  double override_s() const { return override_s_; }

 private:
  SysidPlan plan_;
  RovParameters vehicle_;
  ControllerGains gains_;
  std::optional<DepthAutopilot> override_;
  double recovery_depth_m_ = 0.0;
  int overrides_ = 0;
  double override_s_ = 0.0;
};

std::unique_ptr<Pilot> make_pilot(PlanKind kind, std::uint64_t seed,
                                  const RovParameters& vehicle = RovParameters::bluerov2_heavy());

}  // namespace anemone::sample_missions
