// simulate: the sample ROV missions, into the database, as CSV files, or over UDP.
#include <cmath>
#include <filesystem>
#include <iostream>

#include "anemone/logger/store.hpp"
#include "anemone/sample_missions/simulator.hpp"
#include "anemone/schema/numbers.hpp"
#include "commands.hpp"

namespace anemone::cli {
namespace {

namespace sm = sample_missions;

struct SimulateArgs {
  std::string plan;
  std::uint64_t seed = 1;
  std::string mission;
  std::string udp;
  std::string csv_dir;
  double speed = 1.0;
  double duration_s = 0.0;  // 0: the plan's own length
  bool json = false;
};

// "HOST:PORT" -> host, port (the last colon separates them).
std::pair<std::string, int> split_host_port(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) {
    throw Error("--udp expects HOST:PORT (for example 127.0.0.1:5760), got '" + text + "'");
  }
  auto port = parse_int(std::string_view(text).substr(colon + 1));
  if (!port || *port <= 0 || *port > 65535) {
    throw Error("--udp: port must be 1..65535, got '" + text.substr(colon + 1) + "'");
  }
  return {text.substr(0, colon), static_cast<int>(*port)};
}

std::string command_line(const SimulateArgs& a) {
  std::string s = "anemone simulate --plan " + a.plan + " --seed " + std::to_string(a.seed);
  if (a.duration_s > 0) s += " --duration " + format_double(a.duration_s);
  return s;
}

std::int64_t depth_readings(const sm::SimulatedMission& m) {
  std::int64_t n = 0;
  for (std::size_t i = 0; i < m.state.size(); ++i) n += std::isfinite(m.state.value(i, 0)) ? 1 : 0;
  return n;
}

void run_simulate(Context& ctx, const SimulateArgs& a) {
  const sm::PlanKind kind = sm::parse_plan(a.plan);
  sm::SimulationOptions options;
  options.seed = a.seed;
  if (a.duration_s > 0) options.duration_s = a.duration_s;
  if (!a.udp.empty() && !(a.speed >= 0.0 && std::isfinite(a.speed))) {
    throw Error(
        "--speed must be >= 0 (1 real time, 20 twenty times faster, 0 as fast as "
        "pacing allows)");
  }
  const sm::SimulatedMission m = sm::simulate_plan(kind, options);

  nlohmann::json summary = {{"plan", m.plan},
                            {"seed", m.seed},
                            {"duration_s", m.duration_s},
                            {"streams",
                             {{"control", {{"samples", m.control.size()}, {"rate_hz", 50}}},
                              {"state",
                               {{"samples", m.state.size()},
                                {"rate_hz", 20},
                                {"depth_readings", depth_readings(m)},
                                {"heading_readings", m.state.size()}}}}},
                            {"axis_control", axis_control_json(m.axis_control)}};
  std::string where;
  if (!a.mission.empty()) {
    auto db = ctx.open_db();
    logger::MissionStore store(db);
    logger::MissionMeta meta;
    meta.name = a.mission;
    meta.vehicle = "BlueROV2 Heavy (simulated)";
    meta.site = "simulator";
    meta.task = m.plan;
    meta.notes = command_line(a);
    sm::write_mission(store, meta, m);
    summary["mission"] = a.mission;
    summary["db"] = db.path().string();
    where = "mission '" + a.mission + "' in " + db.path().string();
  } else if (!a.csv_dir.empty()) {
    nlohmann::json files = nlohmann::json::array();
    for (const auto& f : sm::write_csv(m, a.csv_dir)) {
      files.push_back({{"path", f.string()}, {"bytes", std::filesystem::file_size(f)}});
    }
    summary["files"] = files;
    where = a.csv_dir + " (control.csv, state.csv, mapping.toml)";
  } else {
    auto [host, port] = split_host_port(a.udp);
    sm::UdpOptions udp;
    udp.host = host;
    udp.port = port;
    udp.speed = a.speed;
    ctx.log("streaming " + m.plan + " (" + format_fixed(m.duration_s, 1) + " s) to " + a.udp +
            (a.speed > 0 ? " at " + format_double(a.speed) + "x" : " as fast as pacing allows"));
    const sm::UdpSummary sent = sm::send_udp(m, udp);
    summary["udp"] = {{"target", a.udp},     {"speed", a.speed},
                      {"lines", sent.lines}, {"datagrams", sent.datagrams},
                      {"bytes", sent.bytes}, {"wall_s", sent.wall_s}};
    where = a.udp + " (" + std::to_string(sent.datagrams) + " datagrams, " +
            std::to_string(sent.lines) + " lines, " + format_fixed(sent.wall_s, 2) + " s)";
  }
  if (a.json) {
    print_json(summary);
    return;
  }
  std::cout << "simulated " << m.plan << " (seed " << m.seed
            << "): " << format_fixed(m.duration_s, 2) << " s, control " << m.control.size()
            << " samples (50 Hz), state " << m.state.size() << " samples (heading 20 Hz, depth "
            << depth_readings(m) << " readings at 10 Hz) -> " << where << '\n';
}

void register_simulate(CLI::App& app, Context& ctx) {
  static SimulateArgs args;
  auto* cmd = app.add_subcommand(
      "simulate",
      "Simulate a sample mission of a BlueROV2 Heavy (surge, heave, yaw; sensor quantization, "
      "noise, multi-rate streams): into the database (--mission), as CSV files with an import "
      "mapping (--csv), or as JSON lines over UDP to a running recorder (--udp)");
  cmd->add_option("--plan", args.plan,
                  "transit (to an operating area), approach (to a structure), both under an "
                  "autopilot, or sysid (an open-loop identification trial)")
      ->required()
      ->check(CLI::IsMember({"transit", "approach", "sysid"}));
  cmd->add_option("--seed", args.seed, "Seed of every random choice (same seed, same mission)")
      ->default_val(1)
      ->check(kSeed);
  auto* mission = cmd->add_option("--mission", args.mission, "Write the mission into the database");
  auto* udp = cmd->add_option("--udp", args.udp, "Stream to a recorder at HOST:PORT")
                  ->type_name("HOST:PORT");
  auto* csv = cmd->add_option("--csv,--out-dir", args.csv_dir,
                              "Write control.csv, state.csv and mapping.toml into DIR")
                  ->type_name("DIR");
  mission->excludes(udp)->excludes(csv);
  udp->excludes(csv);
  cmd->add_option("--speed", args.speed,
                  "With --udp: 1 real time, 20 twenty times faster, 0 as fast as pacing allows")
      ->default_val(1.0)
      ->needs(udp);
  cmd->add_option("--duration", args.duration_s,
                  "Mission length in seconds, at most 86400 (default: the plan's; longer holds "
                  "the last setpoints)")
      ->type_name("SECONDS")
      ->default_str("")  // 0 means "the plan's": do not print it as a default
      ->check(kPositiveNumber);
  cmd->add_flag("--json", args.json, "Print one JSON document (the summary)");
  cmd->callback([&ctx] {
    if (args.mission.empty() && args.udp.empty() && args.csv_dir.empty()) {
      throw CLI::RequiredError("one of --mission, --udp, --csv");
    }
    run_simulate(ctx, args);
  });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(50, register_simulate);

}  // namespace anemone::cli
