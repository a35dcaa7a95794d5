// The simulator's streams: sensor quantization, rates, clocks, determinism, saturation, and the
// plausibility of the two sample plans (sample_missions/simulator.hpp, plans.hpp).
#include <catch2/catch.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <numbers>

#include "anemone/sample_missions/plans.hpp"
#include "anemone/sample_missions/simulator.hpp"
#include "anemone/schema/error.hpp"

namespace sm = anemone::sample_missions;
using anemone::logger::SampleBatch;

namespace {

constexpr std::int64_t kMs = 1'000'000;
// A quantized reading times 1/resolution is an integer up to the rounding of one division.
constexpr double kQuantumTolerance = 1e-9;

class ConstantPilot : public sm::Pilot {
 public:
  ConstantPilot(sm::Thrust tau, sm::RovState start, double duration)
      : tau_(tau), start_(start), duration_(duration) {}
  sm::RovState initial_state() const override { return start_; }
  double duration_s() const override { return duration_; }
  sm::Thrust command(const sm::Observation&, double) override { return tau_; }

 private:
  sm::Thrust tau_;
  sm::RovState start_;
  double duration_;
};

bool is_multiple(double value, double step) {
  const double k = value / step;
  return std::abs(k - std::round(k)) < kQuantumTolerance;
}

// Bitwise equality of two batches (NaN == NaN when the bits agree).
bool same_bits(const SampleBatch& a, const SampleBatch& b) {
  if (a.recv_ns != b.recv_ns || a.src_ns != b.src_ns || a.seq != b.seq) return false;
  if (a.values.size() != b.values.size()) return false;
  for (std::size_t i = 0; i < a.values.size(); ++i) {
    if (std::bit_cast<std::uint64_t>(a.values[i]) != std::bit_cast<std::uint64_t>(b.values[i])) {
      return false;
    }
  }
  return true;
}

// Least-squares slope of the finite depth readings between t0 and t1 [m/s].
double depth_slope(const sm::SimulatedMission& m, double t0, double t1) {
  double n = 0, st = 0, sd = 0, stt = 0, std_ = 0;
  for (std::size_t i = 0; i < m.state.size(); ++i) {
    const double t = static_cast<double>(m.state.src_ns[i] - m.start_ns) * 1e-9;
    const double d = m.state.value(i, 0);
    if (t < t0 || t > t1 || !std::isfinite(d)) continue;
    n += 1;
    st += t;
    sd += d;
    stt += t * t;
    std_ += t * d;
  }
  return (n * std_ - st * sd) / (n * stt - st * st);
}

constexpr sm::PlanKind kAllPlans[] = {sm::PlanKind::Transit, sm::PlanKind::Approach,
                                      sm::PlanKind::Sysid};

sm::SimulationOptions quiet_options() {
  sm::SimulationOptions o;
  o.disturbance = {0.0, 0.0, 0.0, 8.0};
  return o;
}

}  // namespace

TEST_CASE("every depth reading is a multiple of 0.1 m and every heading of 0.5 deg in [0, 360)",
          "[sample_missions][simulator]") {
  for (auto kind : kAllPlans) {
    sm::SimulationOptions o;
    o.seed = 7;
    const auto m = sm::simulate_plan(kind, o);
    std::size_t depths = 0;
    for (std::size_t i = 0; i < m.state.size(); ++i) {
      const double depth = m.state.value(i, 0);
      const double heading = m.state.value(i, 1);
      if (std::isfinite(depth)) {
        ++depths;
        CHECK(is_multiple(depth, 0.1));
        CHECK(depth >= 0.0);
      }
      REQUIRE(std::isfinite(heading));
      CHECK(is_multiple(heading, 0.5));
      CHECK(heading >= 0.0);
      CHECK(heading < 360.0);
    }
    CHECK(depths == (m.state.size() + 1) / 2);
  }
}

TEST_CASE("readings differ from the truth by at most half a quantum plus the sensor noise",
          "[sample_missions][simulator]") {
  sm::SimulationOptions o;
  const auto m = sm::simulate_plan(sm::PlanKind::Transit, o);
  // The truth is kept at control instants (every 20 ms); state rows fall on every 50 ms, so
  // rows at multiples of 100 ms meet a truth sample exactly.
  const double depth_bound = 0.05 + 5 * o.sensors.depth_noise_m;
  const double heading_bound = 0.25 + 5 * o.sensors.heading_noise_deg;
  std::size_t compared = 0;
  for (std::size_t i = 0; i < m.state.size(); i += 2) {
    const std::int64_t dt = m.state.src_ns[i] - m.start_ns;
    REQUIRE(dt % (20 * kMs) == 0);
    const auto& truth = m.truth[static_cast<std::size_t>(dt / (20 * kMs))].state;
    CHECK(std::abs(m.state.value(i, 0) - truth.depth) <= depth_bound);
    double diff = m.state.value(i, 1) - truth.psi * 180.0 / std::numbers::pi;
    diff = std::remainder(diff, 360.0);
    CHECK(std::abs(diff) <= heading_bound);
    ++compared;
  }
  CHECK(compared > 1000);
}

TEST_CASE("controls run at 50 Hz, heading at 20 Hz and depth on every other state row",
          "[sample_missions][simulator]") {
  sm::SimulationOptions o;
  o.duration_s = 30.0;
  const auto m = sm::simulate_plan(sm::PlanKind::Approach, o);
  CHECK(m.duration_s == 30.0);
  REQUIRE(m.control.size() == 1500);
  REQUIRE(m.state.size() == 600);
  REQUIRE(m.control.channels == 3);
  REQUIRE(m.state.channels == 2);
  for (std::size_t i = 0; i < m.control.size(); ++i) {
    CHECK(m.control.src_ns[i] == m.start_ns + static_cast<std::int64_t>(i) * 20 * kMs);
    CHECK(m.control.seq[i] == static_cast<std::int64_t>(i));
  }
  for (std::size_t i = 0; i < m.state.size(); ++i) {
    const std::int64_t dt = m.state.src_ns[i] - m.start_ns;
    CHECK(dt == static_cast<std::int64_t>(i) * 50 * kMs);
    CHECK(m.state.seq[i] == static_cast<std::int64_t>(i));
    // Depth at 10 Hz: exactly the rows at multiples of 100 ms.
    CHECK(std::isfinite(m.state.value(i, 0)) == (dt % (100 * kMs) == 0));
  }
}

TEST_CASE("receive time is source time plus 20 +- 5 ms, in whole microseconds",
          "[sample_missions][simulator]") {
  const auto m = sm::simulate_plan(sm::PlanKind::Transit, {});
  std::int64_t lo = INT64_MAX, hi = INT64_MIN;
  double sum = 0;
  for (const SampleBatch* b : {&m.control, &m.state}) {
    for (std::size_t i = 0; i < b->size(); ++i) {
      const std::int64_t delay = b->recv_ns[i] - b->src_ns[i];
      CHECK(b->recv_ns[i] % 1000 == 0);
      lo = std::min(lo, delay);
      hi = std::max(hi, delay);
      sum += static_cast<double>(delay);
      if (i > 0) CHECK(b->recv_ns[i] > b->recv_ns[i - 1]);  // the jitter never reorders
    }
  }
  CHECK(lo >= 15 * kMs);
  CHECK(hi <= 25 * kMs);
  CHECK(hi - lo > 9 * kMs);  // the jitter spans its range
  const double mean = sum / static_cast<double>(m.control.size() + m.state.size());
  CHECK(mean == Approx(20.0 * kMs).margin(0.2 * kMs));
  CHECK(m.start_ns == sm::default_start_ns(sm::PlanKind::Transit));
}

TEST_CASE("the same seed gives the same mission bit for bit, another seed another mission",
          "[sample_missions][simulator]") {
  for (auto kind : kAllPlans) {
    sm::SimulationOptions o;
    o.seed = 42;
    const auto a = sm::simulate_plan(kind, o);
    const auto b = sm::simulate_plan(kind, o);
    CHECK(same_bits(a.control, b.control));
    CHECK(same_bits(a.state, b.state));
    o.seed = 43;
    const auto c = sm::simulate_plan(kind, o);
    CHECK_FALSE(same_bits(a.control, c.control));
    CHECK_FALSE(same_bits(a.state, c.state));
  }
  // The plans' own variation comes from the seed too.
  CHECK(sm::make_plan(sm::PlanKind::Transit, 1).duration_s ==
        sm::make_plan(sm::PlanKind::Transit, 1).duration_s);
  CHECK(sm::make_plan(sm::PlanKind::Transit, 1).duration_s !=
        sm::make_plan(sm::PlanKind::Transit, 2).duration_s);
}

TEST_CASE("two plans flown with the same seed do not share their sensor noise",
          "[sample_missions][simulator]") {
  sm::SimulationOptions o;
  o.duration_s = 5.0;
  const auto t = sm::simulate_plan(sm::PlanKind::Transit, o);
  const auto a = sm::simulate_plan(sm::PlanKind::Approach, o);
  // Both start holding depth with no surge: identical noise would give identical tau_z.
  std::size_t equal = 0;
  for (std::size_t i = 0; i < 100; ++i) equal += t.control.value(i, 1) == a.control.value(i, 1);
  CHECK(equal < 20);
}

TEST_CASE("logged commands never exceed the thruster limits, even when the pilot asks more",
          "[sample_missions][simulator]") {
  const sm::RovParameters p;
  sm::RovState start;
  start.depth = 50.0;
  ConstantPilot greedy({500.0, -500.0, 50.0}, start, 10.0);
  const auto m = sm::simulate(greedy, quiet_options());
  for (std::size_t i = 0; i < m.control.size(); ++i) {
    CHECK(m.control.value(i, 0) == p.max_tau_x_n);
    CHECK(m.control.value(i, 1) == -p.max_tau_z_n);
    CHECK(m.control.value(i, 2) == p.max_tau_n_nm);
  }
  for (auto kind : kAllPlans) {
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      sm::SimulationOptions o;
      o.seed = seed;
      const auto mission = sm::simulate_plan(kind, o);
      for (std::size_t i = 0; i < mission.control.size(); ++i) {
        CHECK(std::abs(mission.control.value(i, 0)) <= p.max_tau_x_n);
        CHECK(std::abs(mission.control.value(i, 1)) <= p.max_tau_z_n);
        CHECK(std::abs(mission.control.value(i, 2)) <= p.max_tau_n_nm);
        CHECK(is_multiple(mission.control.value(i, 0), 0.01));
      }
    }
  }
}

TEST_CASE("a constant heave thrust through the whole simulator gives the analytic descent rate",
          "[sample_missions][simulator]") {
  const sm::RovParameters p;
  sm::RovState start;
  start.depth = 5.0;
  const double tau_z = 40.0;
  ConstantPilot pilot({0.0, tau_z, 0.0}, start, 40.0);
  const auto m = sm::simulate(pilot, quiet_options());
  const double c = tau_z - p.buoyancy_n;
  const double w = (-p.damping_w + std::sqrt(p.damping_w * p.damping_w + 4 * p.quadratic_w * c)) /
                   (2 * p.quadratic_w);
  // Over 35 s the readings span ~13 m: quantization (0.1 m) and noise (0.02 m) barely move a
  // least-squares slope over 350 readings.
  CHECK(depth_slope(m, 5.0, 40.0) == Approx(w).margin(0.002));
  CHECK(m.truth.back().state.w == Approx(w).epsilon(1e-9));
}

TEST_CASE("the transit dives, crosses north, keeps its depth within bounds and stops",
          "[sample_missions][plans]") {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    sm::SimulationOptions o;
    o.seed = seed;
    const auto plan = sm::make_plan(sm::PlanKind::Transit, seed);
    const auto m = sm::simulate_plan(sm::PlanKind::Transit, o);
    CHECK(m.duration_s > 150.0);
    CHECK(m.duration_s < 200.0);
    double max_depth = 0, min_depth = 1e9;
    bool north_west = false, north_east = false;
    for (std::size_t i = 0; i < m.state.size(); ++i) {
      const double d = m.state.value(i, 0);
      if (std::isfinite(d)) {
        max_depth = std::max(max_depth, d);
        min_depth = std::min(min_depth, d);
      }
      const double h = m.state.value(i, 1);
      north_west = north_west || h > 300.0;
      north_east = north_east || (h > 0.0 && h < 60.0);
    }
    double deepest_setpoint = 0;
    for (const auto& s : plan.depth_m) deepest_setpoint = std::max(deepest_setpoint, s.value);
    CHECK(min_depth >= 0.0);
    CHECK(min_depth < 1.0);                     // starts near the surface
    CHECK(max_depth > deepest_setpoint - 0.5);  // reaches the deepest setpoint
    CHECK(max_depth < deepest_setpoint + 0.8);  // without a large overshoot
    CHECK(north_west);
    CHECK(north_east);
    const auto& end = m.truth.back().state;
    CHECK(std::abs(end.u) < 0.25);  // drifting with the current at most, not transiting
    CHECK(end.depth == Approx(plan.depth_m.back().value).margin(0.3));
    // Without currents the vehicle comes to rest in the operating area.
    auto calm = quiet_options();
    calm.seed = seed;
    CHECK(std::abs(sm::simulate_plan(sm::PlanKind::Transit, calm).truth.back().state.u) < 0.01);
    double fastest = 0;
    for (const auto& t : m.truth) fastest = std::max(fastest, t.state.u);
    CHECK(fastest > 0.5);  // a transit, not a crawl
    CHECK(fastest < 1.0);
  }
}

TEST_CASE("the approach is slower, corrects its heading in small steps, and ends stopped",
          "[sample_missions][plans]") {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    sm::SimulationOptions o;
    o.seed = seed;
    const auto plan = sm::make_plan(sm::PlanKind::Approach, seed);
    const auto m = sm::simulate_plan(sm::PlanKind::Approach, o);
    CHECK(m.duration_s > 130.0);
    CHECK(m.duration_s < 190.0);
    CHECK(plan.heading_deg.size() >= 6);
    for (std::size_t i = 1; i < plan.heading_deg.size(); ++i) {
      const double step =
          std::remainder(plan.heading_deg[i].value - plan.heading_deg[i - 1].value, 360.0);
      CHECK(std::abs(step) >= 2.0);
      CHECK(std::abs(step) <= 8.0);
    }
    const double d0 = plan.initial.depth;
    double fastest = 0, min_u = 0;
    for (const auto& t : m.truth) {
      fastest = std::max(fastest, t.state.u);
      min_u = std::min(min_u, t.state.u);
      CHECK(t.state.depth > d0 - 1.0);
      CHECK(t.state.depth < d0 + 2.5);
    }
    CHECK(fastest > 0.2);
    CHECK(fastest < 0.5);  // slower than the transit
    CHECK(min_u < 0.0);    // the reverse thrust braked the vehicle backwards a little
    CHECK(std::abs(m.truth.back().state.u) < 0.25);
    auto calm = quiet_options();
    calm.seed = seed;
    CHECK(std::abs(sm::simulate_plan(sm::PlanKind::Approach, calm).truth.back().state.u) < 0.01);
  }
}

// ---- the identification plan -----------------------------------------------------------------

TEST_CASE("the sysid plan asks for thrust within the limits and never saturates",
          "[sample_missions][plans][sysid]") {
  const sm::RovParameters p;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const auto plan = sm::make_sysid_plan(seed);
    for (const auto& s : plan.surge_n) CHECK(std::abs(s.value) <= 90.0);
    for (const auto& s : plan.heave_n) CHECK(std::abs(p.buoyancy_n + s.value) <= 37.0);
    for (const auto& s : plan.yaw_nm) CHECK(std::abs(s.value) <= 1.2);
    sm::SimulationOptions o;
    o.seed = seed;
    const auto m = sm::simulate_plan(sm::PlanKind::Sysid, o);
    for (const auto& t : m.truth) {
      CHECK(std::abs(t.applied.tau_x) < p.max_tau_x_n);
      CHECK(std::abs(t.applied.tau_z) < p.max_tau_z_n);
      CHECK(std::abs(t.applied.tau_n) < p.max_tau_n_nm);
    }
  }
}

TEST_CASE("the sysid plan's commands do not depend on the state inside the depth band",
          "[sample_missions][plans][sysid]") {
  const sm::RovParameters p;
  sm::SysidPilot a(sm::make_sysid_plan(3), p);
  sm::SysidPilot b(sm::make_sysid_plan(3), p);
  sm::Random rng(11);
  constexpr double kDt = 0.02;
  std::size_t tau_n_changes = 0;
  double last_tau_n = 0.0;
  for (int k = 0; k < 20000; ++k) {
    sm::Observation x, y;
    x.time_s = y.time_s = k * kDt;
    // Two unrelated vehicles, both inside the band: the same commands.
    x.estimate = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-2, 2),
                  rng.uniform(2.5, 19.5), rng.uniform(-50, 50)};
    y.estimate = {0.0, 0.0, 0.0, 11.0, 0.0};
    const auto ca = a.command(x, kDt);
    const auto cb = b.command(y, kDt);
    REQUIRE(ca.tau_x == cb.tau_x);
    REQUIRE(ca.tau_z == cb.tau_z);
    REQUIRE(ca.tau_n == cb.tau_n);
    tau_n_changes += ca.tau_n != last_tau_n;
    last_tau_n = ca.tau_n;
  }
  CHECK(tau_n_changes > 100);  // a sequence, not a constant
  CHECK(a.overrides() == 0);
  // Outside the band the depth autopilot takes tau_z (pushing back up from 21 m: less than the
  // trim), and only tau_z.
  sm::Observation deep;
  deep.time_s = 20000 * kDt;
  deep.estimate.depth = 21.0;
  sm::Observation calm = deep;
  calm.estimate.depth = 11.0;
  const auto cd = a.command(deep, kDt);
  const auto cc = b.command(calm, kDt);
  CHECK(a.overriding());
  CHECK(a.overrides() == 1);
  CHECK(cd.tau_z < p.buoyancy_n);
  CHECK(cd.tau_z != cc.tau_z);
  CHECK(cd.tau_x == cc.tau_x);
  CHECK(cd.tau_n == cc.tau_n);
}

TEST_CASE("the sysid plan keeps the depth in its safety band and moves it by metres",
          "[sample_missions][plans][sysid]") {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    INFO("seed " << seed);
    sm::SimulationOptions o;
    o.seed = seed;
    auto pilot = sm::make_pilot(sm::PlanKind::Sysid, seed);
    const auto m = sm::simulate(*pilot, o);
    const auto& sysid = dynamic_cast<const sm::SysidPilot&>(*pilot);
    const auto& plan = sysid.plan();
    double lo = 1e9, hi = -1e9, w_min = 0, w_max = 0;
    for (const auto& t : m.truth) {
      lo = std::min(lo, t.state.depth);
      hi = std::max(hi, t.state.depth);
      w_min = std::min(w_min, t.state.w);
      w_max = std::max(w_max, t.state.w);
    }
    // The override catches the vehicle within half a metre of the band.
    CHECK(lo > plan.depth_min_m - 0.5);
    CHECK(hi < plan.depth_max_m + 0.5);
    CHECK(hi - lo > 4.0);
    CHECK(w_max > 0.2);  // descends and rises at several speeds
    CHECK(w_min < -0.2);
    // Designed around the trim: the override is the exception.
    CHECK(sysid.override_s() < 0.05 * m.duration_s);
  }
}

TEST_CASE("the sysid plan turns the vehicle both ways at many rates, through every heading",
          "[sample_missions][plans][sysid]") {
  constexpr double kRadToDeg = 180.0 / std::numbers::pi;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    sm::SimulationOptions o;
    o.seed = seed;
    const auto m = sm::simulate_plan(sm::PlanKind::Sysid, o);
    double lo = 1e9, hi = -1e9;
    int bins[8] = {};  // |yaw rate| by 10 deg/s
    int left = 0, right = 0;
    for (const auto& t : m.truth) {
      lo = std::min(lo, t.state.psi * kRadToDeg);
      hi = std::max(hi, t.state.psi * kRadToDeg);
      const double r = t.state.r * kRadToDeg;
      ++bins[std::min(7, static_cast<int>(std::abs(r) / 10.0))];
      left += r < -10.0;
      right += r > 10.0;
    }
    CHECK(hi - lo > 360.0);
    // Each of 0-10, 10-20, 20-30, 30-40 deg/s holds at least 5 % of the mission.
    for (int b = 0; b < 4; ++b) CHECK(bins[b] > static_cast<int>(m.truth.size()) / 20);
    CHECK(left > static_cast<int>(m.truth.size()) / 5);
    CHECK(right > static_cast<int>(m.truth.size()) / 5);
  }
}

TEST_CASE("the sysid plan is the same for a seed and another for another seed",
          "[sample_missions][plans][sysid]") {
  const auto a = sm::make_sysid_plan(1);
  const auto b = sm::make_sysid_plan(1);
  const auto c = sm::make_sysid_plan(2);
  auto values = [](const sm::Schedule& s) {
    std::vector<std::pair<double, double>> v;
    for (const auto& e : s) v.emplace_back(e.at_s, e.value);
    return v;
  };
  CHECK(values(a.yaw_nm) == values(b.yaw_nm));
  CHECK(values(a.heave_n) == values(b.heave_n));
  CHECK(values(a.surge_n) == values(b.surge_n));
  CHECK(values(a.yaw_nm) != values(c.yaw_nm));
  CHECK(values(a.heave_n) != values(c.heave_n));
  // Switching times on several scales: dwells from under a second to several seconds.
  double shortest = 1e9, longest = 0;
  for (std::size_t i = 1; i + 1 < a.yaw_nm.size(); ++i) {
    const double dwell = a.yaw_nm[i].at_s - a.yaw_nm[i - 1].at_s;
    shortest = std::min(shortest, dwell);
    longest = std::max(longest, dwell);
  }
  CHECK(shortest < 0.5);
  CHECK(longest > 4.0);
}

TEST_CASE("each mission says which axes ran under the autopilot",
          "[sample_missions][plans][sysid]") {
  using anemone::logger::ControlMode;
  sm::SimulationOptions o;
  o.duration_s = 5.0;
  for (auto kind : {sm::PlanKind::Transit, sm::PlanKind::Approach}) {
    const auto m = sm::simulate_plan(kind, o);
    REQUIRE(m.axis_control.size() == 3);
    CHECK(m.axis_control[0].axis == "surge");
    CHECK(m.axis_control[0].mode == ControlMode::Pilot);
    CHECK(m.axis_control[1].axis == "depth");
    CHECK(m.axis_control[1].mode == ControlMode::Autopilot);
    CHECK(m.axis_control[2].axis == "heading");
    CHECK(m.axis_control[2].mode == ControlMode::Autopilot);
  }
  const auto m = sm::simulate_plan(sm::PlanKind::Sysid, o);
  REQUIRE(m.axis_control.size() == 3);
  for (const auto& a : m.axis_control) CHECK(a.mode == ControlMode::OpenLoop);
  CHECK_THAT(m.axis_control[1].note, Catch::Contains("outside 2-20 m: never"));
  // After an override the note says how long the depth was closed loop.
  sm::SysidPilot pilot(sm::make_sysid_plan(1), sm::RovParameters{});
  sm::Observation deep;
  deep.estimate.depth = 25.0;
  for (int k = 0; k < 10; ++k) pilot.command(deep, 0.02);
  CHECK_THAT(pilot.axis_control()[1].note, Catch::Contains("1 times, 0.2 s closed loop"));
}

TEST_CASE("a duration longer than the plan holds its last setpoints", "[sample_missions][plans]") {
  auto o = quiet_options();
  const double plan_length = sm::make_plan(sm::PlanKind::Transit, 1).duration_s;
  o.duration_s = plan_length + 60.0;
  const auto m = sm::simulate_plan(sm::PlanKind::Transit, o);
  CHECK(m.duration_s == Approx(plan_length + 60.0).margin(0.005));
  const auto& end = m.truth.back();
  CHECK(end.applied.tau_x == 0.0);
  CHECK(std::abs(end.state.u) < 0.01);
  CHECK(end.state.depth ==
        Approx(sm::make_plan(sm::PlanKind::Transit, 1).depth_m.back().value).margin(0.3));
}

TEST_CASE("a sysid mission longer than its plan holds the trim after the trial",
          "[sample_missions][plans][sysid]") {
  auto o = quiet_options();
  const sm::SysidPlan plan = sm::make_sysid_plan(1);
  o.duration_s = plan.duration_s + 30.0;
  const auto m = sm::simulate_plan(sm::PlanKind::Sysid, o);
  const auto& end = m.truth.back();
  CHECK(end.applied.tau_x == 0.0);
  CHECK(end.applied.tau_z == sm::RovParameters{}.buoyancy_n);
  CHECK(end.applied.tau_n == 0.0);
  CHECK(std::abs(end.state.w) < 0.01);
}

TEST_CASE("invalid simulation options are refused with a reason", "[sample_missions][simulator]") {
  sm::SimulationOptions o;
  o.integration_hz = 250;  // 50 Hz fits, 20 Hz does not
  CHECK_THROWS_WITH(sm::simulate_plan(sm::PlanKind::Transit, o), Catch::Contains("heading_hz"));
  o = {};
  o.sensors.jitter_s = 0.03;
  CHECK_THROWS_WITH(sm::simulate_plan(sm::PlanKind::Transit, o), Catch::Contains("jitter"));
  o = {};
  o.duration_s = -1.0;
  CHECK_THROWS_AS(sm::simulate_plan(sm::PlanKind::Transit, o), anemone::Error);
  // Regression (a hostile-input probe): 1e300 s overflowed the step count into an empty mission
  // reported as -4.6e16 s, and 1e7 s ran the machine out of memory.
  for (double huge : {1e7, 1e300}) {
    o.duration_s = huge;
    CHECK_THROWS_WITH(sm::simulate_plan(sm::PlanKind::Transit, o),
                      Catch::Contains("at most 86400"));
  }
  CHECK_THROWS_WITH(sm::parse_plan("transect"),
                    Catch::Contains("transit") && Catch::Contains("approach"));
}
