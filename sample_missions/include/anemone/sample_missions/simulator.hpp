#pragma once
// Runs a pilot against the vehicle model and produces the mission's telemetry streams, with the
// effects of real sensors and a real link; writes the result into a mission store, as CSV files
// with an import mapping, or as JSON lines over UDP to a running recorder.
//
// Streams (the lead's conventions, docs/import.md and sample_missions/vehicles/rov.toml):
// - `control`, 50 Hz: tau_x [N], tau_z [N, positive down], tau_N [N m], role control; the
//   commands as applied (saturated, then quantized to SensorOptions::control_resolution).
// - `state`, 20 Hz rows: heading [deg, wrapped to [0, 360), resolution 0.5, angle] on every
//   row, depth [m, positive down, resolution 0.1] on every other row (10 Hz, the rows whose
//   source time is a multiple of 100 ms); the other rows carry NaN for depth ("no reading").
// Every sample has a source time (the vehicle's clock: start_ns + its sample instant), a
// receive time (source time + latency + uniform jitter, rounded to the microsecond) and a
// sequence number per stream starting at 0.
//
// Sensor model: reading = quantize(truth + N(0, noise^2), resolution), quantize = round half
// away from zero to the nearest multiple; heading is wrapped after quantizing (360 -> 0).
// The autopilot sees its own estimate (truth + small white noise: SensorOptions::estimate_*),
// not the quantized telemetry, like a vehicle whose on-board sensors are finer than its log.
//
// Disturbances: currents and tether pull as Ornstein-Uhlenbeck generalized forces per axis,
// held over each control period (DisturbanceOptions; zero stddev turns them off).
//
// Time stepping: RK4 at integration_hz (default 200 Hz); every stream period must be a whole
// number of integration steps, and commands are held over their control period.
//
// Determinism: every random number comes from Random streams derived from `seed`; the same
// seed and options give the same mission bit for bit on the same build.
//
// Errors: invalid options and I/O failures throw anemone::Error. Threading: free functions,
// no shared state.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "anemone/logger/store.hpp"
#include "anemone/sample_missions/plans.hpp"
#include "anemone/sample_missions/rov_model.hpp"

namespace anemone::sample_missions {

struct SensorOptions {
  double depth_noise_m = 0.02;          // std of the depth sensor before quantization
  double heading_noise_deg = 0.1;       // std of the compass before quantization
  double depth_resolution_m = 0.1;      // the paper's 0.1 m
  double heading_resolution_deg = 0.5;  // the paper's 0.5 deg
  double control_resolution = 0.01;     // [N, N m] of the logged (and applied) commands
  double latency_s = 0.020;             // mean transport latency, source -> receive time
  double jitter_s = 0.005;              // latency jitter, uniform in [-jitter, +jitter]
  // The autopilot's estimate: truth + white noise of these std.
  double estimate_depth_noise_m = 0.01;
  double estimate_heave_noise_mps = 0.02;
  double estimate_heading_noise_deg = 0.2;
  double estimate_yaw_rate_noise_dps = 0.5;
  double estimate_surge_noise_mps = 0.02;
};

struct DisturbanceOptions {
  double surge_n = 2.0;  // stationary std of each generalized force
  double heave_n = 2.0;
  double yaw_nm = 0.2;
  double time_constant_s = 8.0;
};

struct SimulationOptions {
  std::uint64_t seed = 1;
  // Mixed into the seed of every noise stream of the simulation (sensors, estimator,
  // disturbances, link), so that two plans flown with the same seed do not share their noise.
  // simulate_plan() sets it from the plan; 0 for a custom pilot.
  std::uint64_t noise_salt = 0;
  // Mission length [s], at most 86400; nullopt: the pilot's duration_s(). Longer than the plan
  // holds its last setpoints; shorter truncates it.
  std::optional<double> duration_s;
  int integration_hz = 200;
  int control_hz = 50;
  int heading_hz = 20;
  int depth_hz = 10;
  // Vehicle clock at t = 0 [ns since the Unix epoch]; nullopt: the plan's default
  // (default_start_ns).
  std::optional<std::int64_t> start_ns;
  SensorOptions sensors;
  DisturbanceOptions disturbance;
  RovParameters vehicle = RovParameters::bluerov2_heavy();

  // Throws anemone::Error explaining the first problem: non-positive rates, a stream period
  // that is not a whole number of integration steps, heading_hz not a multiple of depth_hz
  // (depth rides on heading rows), negative noise, jitter >= latency, a duration <= 0.
  void validate() const;
};

// The vehicle clock at the start of the sample missions: 2022-12-01T15:40:08Z for transit (the
// issue's example datagram), 2022-12-01T16:25:00Z for approach, 2022-12-01T14:30:00Z for sysid
// (the identification trial flown before the tasks).
std::int64_t default_start_ns(PlanKind kind);

// The truth at each control instant, for tests and plots.
struct TruthSample {
  double time_s = 0.0;
  RovState state;
  Thrust applied;      // saturated, quantized command held over the period
  Thrust disturbance;  // external forces over the period
};

struct SimulatedMission {
  std::string plan;  // "transit", "approach", "sysid", or "custom" for another Pilot
  std::uint64_t seed = 0;
  double duration_s = 0.0;
  std::int64_t start_ns = 0;
  logger::SampleBatch control;  // channels tau_x, tau_z, tau_N (3), with src_ns and seq
  logger::SampleBatch state;    // channels depth, heading (2), with src_ns and seq
  std::vector<TruthSample> truth;
  // How the pilot commanded each axis (Pilot::axis_control() after the mission): what the
  // mission's record says (write_mission stores it; CSV files cannot carry it).
  std::vector<logger::AxisControl> axis_control;
};

// The streams' specs, as in sample_missions/vehicles/rov.toml (source "simulator", with
// source time).
logger::StreamSpec control_stream_spec();
logger::StreamSpec state_stream_spec();

// Runs `pilot` (its initial_state(), duration_s(), commands) under `options`. The pilot is
// advanced; pass a fresh one per mission.
SimulatedMission simulate(Pilot& pilot, const SimulationOptions& options);
// Runs the sample plan `kind` with options.seed (start time default_start_ns(kind)).
SimulatedMission simulate_plan(PlanKind kind, const SimulationOptions& options);

// ---- outputs ---------------------------------------------------------------------------------

// Creates mission meta.name (state recording), adds both streams, appends the samples in chunks
// of up to `rows_per_chunk` rows, records mission.axis_control and closes it, all in one
// transaction: the mission appears complete or not at all. Throws Error when the name is taken.
logger::MissionInfo write_mission(logger::MissionStore& store, const logger::MissionMeta& meta,
                                  const SimulatedMission& mission,
                                  std::size_t rows_per_chunk = 2000);

// Writes DIR/control.csv and DIR/state.csv (creating DIR), one row per sample:
//   control.csv: seq,t,recv_time,tau_x,tau_z,tau_N
//   state.csv:   seq,t,recv_time,depth,heading     (depth empty when there is no reading)
// t and recv_time are seconds since the Unix epoch with 3 and 6 decimals (exact: sample
// instants are whole milliseconds, receive times whole microseconds); values are written with
// the shortest decimal that reads back to the same double. Also writes DIR/mapping.toml, the
// import mapping (mapping_toml()). Returns the files written.
std::vector<std::filesystem::path> write_csv(const SimulatedMission& mission,
                                             const std::filesystem::path& dir);
// The import mapping for the files of write_csv (docs/import.md's format).
std::string mapping_toml();

// One JSON object per sample, in the UDP line protocol: {"stream":"control","t":<source time,
// s>,"seq":N,"tau_x":..,"tau_z":..,"tau_N":..}; state lines omit "depth" when there is no
// reading. Lines of both streams are merged in source-time order (control first on ties).
struct TimedLine {
  std::int64_t src_ns = 0;
  std::string text;  // without the trailing newline
};
std::vector<TimedLine> json_lines(const SimulatedMission& mission);

struct UdpOptions {
  std::string host = "127.0.0.1";  // numeric IPv4 address or a name resolved with getaddrinfo
  int port = 0;
  // 1 real time, 20 twenty times faster, 0 as fast as pacing allows.
  double speed = 1.0;
  std::size_t max_datagram_bytes = 1400;  // several lines per datagram, never split a line
  // At least this long between two datagrams (wall clock), so that a recorder on loopback
  // drains its socket before the kernel buffer overflows. It also coalesces lines that fall due
  // within one interval into one datagram.
  double min_interval_s = 0.002;
};

struct UdpSummary {
  std::int64_t lines = 0;
  std::int64_t datagrams = 0;
  std::int64_t bytes = 0;
  double wall_s = 0.0;
};

// Sends json_lines(mission) to host:port over UDP, pacing by source time / speed. Blocks until
// the last datagram is sent. Throws Error when the address does not resolve or sending fails.
UdpSummary send_udp(const SimulatedMission& mission, const UdpOptions& options);

}  // namespace anemone::sample_missions
