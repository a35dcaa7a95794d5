// The simulator's outputs: the mission store, CSV files with their mapping (through the real
// importer), JSON lines, UDP to a real socket on loopback, and the committed sample missions.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <thread>

#include <nlohmann/json.hpp>

#include "anemone/logger/importer.hpp"
#include "anemone/logger/mapping.hpp"
#include "anemone/logger/vehicle_config.hpp"
#include "anemone/sample_missions/simulator.hpp"
#include "anemone/schema/database.hpp"
#include "support.hpp"

namespace sm = anemone::sample_missions;
namespace lg = anemone::logger;
using anemone::schema::Database;
using anemone::test::TempDir;

namespace {

bool same_bits(const lg::SampleBatch& a, const lg::SampleBatch& b) {
  UNSCOPED_INFO("recv " << (a.recv_ns == b.recv_ns) << " src " << (a.src_ns == b.src_ns) << " seq "
                        << (a.seq == b.seq) << " n " << a.size() << "/" << b.size());
  for (std::size_t i = 0; i < std::min(a.values.size(), b.values.size()); ++i) {
    if (std::bit_cast<std::uint64_t>(a.values[i]) != std::bit_cast<std::uint64_t>(b.values[i])) {
      UNSCOPED_INFO("value " << i << ": " << a.values[i] << " vs " << b.values[i]);
      break;
    }
  }
  if (a.recv_ns != b.recv_ns || a.src_ns != b.src_ns || a.seq != b.seq) return false;
  if (a.channels != b.channels || a.values.size() != b.values.size()) return false;
  for (std::size_t i = 0; i < a.values.size(); ++i) {
    if (std::bit_cast<std::uint64_t>(a.values[i]) != std::bit_cast<std::uint64_t>(b.values[i])) {
      return false;
    }
  }
  return true;
}

void check_same_channels(const lg::StreamSpec& a, const lg::StreamSpec& b) {
  INFO("stream " << a.name << " vs " << b.name);
  CHECK(a.name == b.name);
  CHECK(a.has_source_time == b.has_source_time);
  REQUIRE(a.channels.size() == b.channels.size());
  for (std::size_t i = 0; i < a.channels.size(); ++i) {
    INFO("channel " << a.channels[i].name);
    CHECK(a.channels[i].name == b.channels[i].name);
    CHECK(a.channels[i].role == b.channels[i].role);
    CHECK(a.channels[i].unit == b.channels[i].unit);
    CHECK(a.channels[i].resolution == b.channels[i].resolution);
    CHECK(a.channels[i].is_angle == b.channels[i].is_angle);
  }
}

sm::SimulatedMission short_mission(double seconds, sm::PlanKind kind = sm::PlanKind::Approach) {
  sm::SimulationOptions o;
  o.duration_s = seconds;
  return sm::simulate_plan(kind, o);
}

// A UDP socket on 127.0.0.1 with a free port, collecting datagrams on its own thread until
// stop() (after a short quiet period, so that nothing in flight is missed).
class UdpCollector {
 public:
  UdpCollector() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    REQUIRE(fd_ >= 0);
    int size = 8 << 20;
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = 0;
    REQUIRE(::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
    socklen_t len = sizeof addr;
    REQUIRE(::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0);
    port_ = ntohs(addr.sin_port);
    thread_ = std::thread([this] { run(); });
  }
  ~UdpCollector() {
    stop();
    ::close(fd_);
  }
  int port() const { return port_; }
  // Waits until no datagram arrived for 300 ms, then stops collecting.
  void stop() {
    stopping_ = true;
    if (thread_.joinable()) thread_.join();
  }
  const std::vector<std::string>& datagrams() const { return datagrams_; }

 private:
  void run() {
    std::vector<char> buf(65536);
    auto quiet_since = std::chrono::steady_clock::now();
    for (;;) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) > 0) {
        const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
        if (n > 0) datagrams_.emplace_back(buf.data(), static_cast<std::size_t>(n));
        quiet_since = std::chrono::steady_clock::now();
        continue;
      }
      if (stopping_ &&
          std::chrono::steady_clock::now() - quiet_since > std::chrono::milliseconds(300)) {
        return;
      }
    }
  }
  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stopping_{false};
  std::thread thread_;
  std::vector<std::string> datagrams_;
};

std::vector<nlohmann::json> lines_of(const std::vector<std::string>& datagrams) {
  std::vector<nlohmann::json> out;
  for (const auto& d : datagrams) {
    REQUIRE(!d.empty());
    REQUIRE(d.back() == '\n');  // a line is never split across datagrams
    std::size_t start = 0;
    while (start < d.size()) {
      const auto end = d.find('\n', start);
      out.push_back(nlohmann::json::parse(d.substr(start, end - start)));
      start = end + 1;
    }
  }
  return out;
}

// Checks that `lines` are exactly the samples of `m`: per stream in order, seq contiguous from
// 0, source times and values as simulated, depth missing on rows without a reading.
void check_lines_match(const std::vector<nlohmann::json>& lines, const sm::SimulatedMission& m) {
  std::size_t c = 0, s = 0;
  for (const auto& j : lines) {
    const std::string stream = j.at("stream");
    if (stream == "control") {
      REQUIRE(c < m.control.size());
      CHECK(j.at("seq").get<std::int64_t>() == m.control.seq[c]);
      CHECK(std::llround(j.at("t").get<double>() * 1000.0) == m.control.src_ns[c] / 1'000'000);
      CHECK(j.at("tau_x").get<double>() == m.control.value(c, 0));
      CHECK(j.at("tau_z").get<double>() == m.control.value(c, 1));
      CHECK(j.at("tau_N").get<double>() == m.control.value(c, 2));
      ++c;
    } else {
      REQUIRE(stream == "state");
      REQUIRE(s < m.state.size());
      CHECK(j.at("seq").get<std::int64_t>() == m.state.seq[s]);
      const double depth = m.state.value(s, 0);
      CHECK(j.contains("depth") == std::isfinite(depth));
      if (std::isfinite(depth)) CHECK(j.at("depth").get<double>() == depth);
      CHECK(j.at("heading").get<double>() == m.state.value(s, 1));
      ++s;
    }
  }
  CHECK(c == m.control.size());
  CHECK(s == m.state.size());
}

}  // namespace

TEST_CASE("a simulated mission is written closed, complete, with the samples as simulated",
          "[sample_missions][outputs]") {
  auto db = Database::open_memory();
  lg::MissionStore store(db);
  const auto m = short_mission(20.0);
  lg::MissionMeta meta{"sim", "BlueROV2 Heavy (simulated)", "simulator", "approach", ""};
  const auto info = sm::write_mission(store, meta, m, 300);
  CHECK(info.state == lg::MissionState::Closed);
  const auto streams = store.streams(info.id);
  REQUIRE(streams.size() == 2);
  check_same_channels(streams[0].spec, sm::control_stream_spec());
  check_same_channels(streams[1].spec, sm::state_stream_spec());
  CHECK(same_bits(store.read(streams[0].id), m.control));
  CHECK(same_bits(store.read(streams[1].id), m.state));
  CHECK(store.origin_ns(info.id) == std::min(m.control.recv_ns[0], m.state.recv_ns[0]));
  // How each axis was commanded, as the simulation says.
  const auto axes = store.axis_control(info.id);
  REQUIRE(axes.size() == m.axis_control.size());
  for (std::size_t i = 0; i < axes.size(); ++i) {
    CHECK(axes[i].axis == m.axis_control[i].axis);
    CHECK(axes[i].mode == m.axis_control[i].mode);
    CHECK(axes[i].note == m.axis_control[i].note);
  }
  // A second mission of the same name is refused and leaves the first untouched.
  CHECK_THROWS_WITH(sm::write_mission(store, meta, m), Catch::Contains("already exists"));
  CHECK(store.list_missions().size() == 1);
}

TEST_CASE("the simulator's streams declare what sample_missions/vehicles/rov.toml declares",
          "[sample_missions][outputs]") {
  const auto config =
      lg::load_vehicle_config(anemone::test::source_dir() / "sample_missions/vehicles/rov.toml");
  const auto control = config.stream_index("control");
  const auto state = config.stream_index("state");
  REQUIRE(control);
  REQUIRE(state);
  check_same_channels(config.streams[*control].spec("simulator"), sm::control_stream_spec());
  check_same_channels(config.streams[*state].spec("simulator"), sm::state_stream_spec());
}

TEST_CASE("CSV files imported with their mapping give back the simulated samples exactly",
          "[sample_missions][outputs]") {
  TempDir dir;
  const auto m = short_mission(30.0, sm::PlanKind::Transit);
  const auto files = sm::write_csv(m, dir.path());
  REQUIRE(files.size() == 3);
  const auto mapping = lg::load_mapping(dir / "mapping.toml");
  auto db = Database::open_memory();
  lg::MissionStore store(db);
  lg::ImportOptions options;
  options.dir = dir.path();
  options.mission = "imported";
  const auto summary = lg::import_files(store, mapping, options);
  CHECK(summary.rows == static_cast<std::int64_t>(m.control.size() + m.state.size()));
  CHECK(summary.gaps.empty());
  const auto info = store.get_mission("imported");
  auto control = store.find_stream(info.id, "control");
  auto state = store.find_stream(info.id, "state");
  REQUIRE(control);
  REQUIRE(state);
  check_same_channels(control->spec, sm::control_stream_spec());
  check_same_channels(state->spec, sm::state_stream_spec());
  CHECK(same_bits(store.read(control->id), m.control));
  CHECK(same_bits(store.read(state->id), m.state));
}

TEST_CASE("the committed mapping is the one the simulator writes", "[sample_missions][outputs]") {
  const auto committed = anemone::test::source_dir() / "sample_missions/mappings/sample_rov.toml";
  CHECK(anemone::test::read_file(committed) == sm::mapping_toml());
}

TEST_CASE("the committed sample missions are what their seeds regenerate, byte for byte",
          "[sample_missions][outputs]") {
  // sample_missions/README.md: `anemone simulate --plan P --seed 1 --csv sample_missions/P`.
  for (auto kind : {sm::PlanKind::Transit, sm::PlanKind::Approach, sm::PlanKind::Sysid}) {
    const std::string name(sm::to_string(kind));
    INFO("plan " << name);
    TempDir dir;
    sm::SimulationOptions o;
    o.seed = 1;
    sm::write_csv(sm::simulate_plan(kind, o), dir.path());
    const auto committed = anemone::test::source_dir() / "sample_missions" / name;
    for (const char* file : {"control.csv", "state.csv"}) {
      INFO(file);
      const std::string expected = anemone::test::read_file(committed / file);
      // "Small files": the 400 s identification trial within about 2.5 times the others.
      CHECK(expected.size() < (kind == sm::PlanKind::Sysid ? 1'200'000u : 500'000u));
      CHECK((anemone::test::read_file(dir / file) == expected));
    }
  }
}

TEST_CASE("JSON lines follow the line protocol and merge both streams by source time",
          "[sample_missions][outputs]") {
  const auto m = short_mission(4.0);
  const auto lines = sm::json_lines(m);
  REQUIRE(lines.size() == m.control.size() + m.state.size());
  for (std::size_t i = 1; i < lines.size(); ++i) CHECK(lines[i - 1].src_ns <= lines[i].src_ns);
  // The first line: control at the vehicle clock's start, written as exact decimal seconds.
  CHECK(lines[0].text.rfind("{\"stream\":\"control\",\"t\":1669911900,\"seq\":0,\"tau_x\":", 0) ==
        0);
  CHECK(lines[1].text.rfind("{\"stream\":\"state\",\"t\":1669911900,\"seq\":0,\"depth\":", 0) == 0);
  std::vector<nlohmann::json> parsed;
  for (const auto& l : lines) parsed.push_back(nlohmann::json::parse(l.text));
  check_lines_match(parsed, m);
  CHECK(lines[2].text.find("\"t\":1669911900.02,") != std::string::npos);
}

TEST_CASE("a mission sent over UDP to a real loopback socket arrives complete and in order",
          "[sample_missions][outputs][udp]") {
  const auto m = short_mission(10.0);
  UdpCollector collector;
  sm::UdpOptions options;
  options.port = collector.port();
  options.speed = 0.0;
  const auto sent = sm::send_udp(m, options);
  collector.stop();
  CHECK(sent.lines == static_cast<std::int64_t>(m.control.size() + m.state.size()));
  REQUIRE(collector.datagrams().size() == static_cast<std::size_t>(sent.datagrams));
  std::int64_t bytes = 0;
  for (const auto& d : collector.datagrams()) {
    CHECK(d.size() <= options.max_datagram_bytes);
    bytes += static_cast<std::int64_t>(d.size());
  }
  CHECK(bytes == sent.bytes);
  CHECK(sent.datagrams < sent.lines / 5);  // several lines per datagram
  check_lines_match(lines_of(collector.datagrams()), m);
}

TEST_CASE("at --speed 20 a mission takes a twentieth of its duration on the wall clock",
          "[sample_missions][outputs][udp]") {
  const auto m = short_mission(4.0);
  UdpCollector collector;
  sm::UdpOptions options;
  options.port = collector.port();
  options.speed = 20.0;
  const auto sent = sm::send_udp(m, options);
  collector.stop();
  // The last sample is due at (4 s - 20 ms) / 20 = 0.199 s; sleeping never wakes early.
  CHECK(sent.wall_s >= 0.199);
  CHECK(sent.wall_s < 4.0);  // faster than real time, even on a loaded machine
  check_lines_match(lines_of(collector.datagrams()), m);
}

TEST_CASE("sending to an unresolvable host or a bad port is an error naming it",
          "[sample_missions][outputs][udp]") {
  const auto m = short_mission(1.0);
  sm::UdpOptions options;
  options.port = 0;
  CHECK_THROWS_WITH(sm::send_udp(m, options), Catch::Contains("port"));
  options.port = 9;
  options.host = "no-such-host.invalid";
  CHECK_THROWS_WITH(sm::send_udp(m, options), Catch::Contains("no-such-host.invalid"));
}

// ---- the command line ------------------------------------------------------------------------

TEST_CASE("anemone simulate --mission writes a closed mission and reports its samples",
          "[sample_missions][cli]") {
  TempDir dir;
  const std::string db = (dir / "a.db").string();
  auto r = anemone::test::run_anemone({"--db", db, "simulate", "--plan", "transit", "--seed", "3",
                                       "--duration", "12", "--mission", "t3", "--json"});
  REQUIRE(r.exit_code == 0);
  const auto summary = nlohmann::json::parse(r.out);
  CHECK(summary["duration_s"] == 12.0);
  CHECK(summary["streams"]["control"]["samples"] == 600);
  CHECK(summary["streams"]["state"]["samples"] == 240);
  CHECK(summary["streams"]["state"]["depth_readings"] == 120);
  r = anemone::test::run_anemone({"--db", db, "missions", "show", "t3", "--json"});
  REQUIRE(r.exit_code == 0);
  const auto shown = nlohmann::json::parse(r.out);
  CHECK(shown["state"] == "closed");
  CHECK(shown["task"] == "transit");
  CHECK(shown["samples"] == 840);
  CHECK(shown["notes"] == "anemone simulate --plan transit --seed 3 --duration 12");
  REQUIRE(shown["axis_control"].size() == 3);
  CHECK(shown["axis_control"][1]["axis"] == "depth");
  CHECK(shown["axis_control"][1]["mode"] == "autopilot");
  CHECK(shown["axis_control"][2]["axis"] == "heading");
  CHECK(shown["axis_control"][2]["mode"] == "autopilot");
  // The identification trial flies every axis in open loop.
  r = anemone::test::run_anemone(
      {"--db", db, "simulate", "--plan", "sysid", "--duration", "5", "--mission", "id", "--json"});
  REQUIRE(r.exit_code == 0);
  CHECK(nlohmann::json::parse(r.out)["axis_control"][0]["mode"] == "open_loop");
  r = anemone::test::run_anemone({"--db", db, "missions", "show", "id", "--json"});
  REQUIRE(r.exit_code == 0);
  const auto sysid = nlohmann::json::parse(r.out);
  CHECK(sysid["task"] == "sysid");
  REQUIRE(sysid["axis_control"].size() == 3);
  for (const auto& axis : sysid["axis_control"]) CHECK(axis["mode"] == "open_loop");
  // The same name again is refused (exit 1, one line).
  r = anemone::test::run_anemone(
      {"--db", db, "simulate", "--plan", "transit", "--duration", "2", "--mission", "t3"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("already exists") != std::string::npos);
}

TEST_CASE("anemone simulate needs exactly one target and a known plan", "[sample_missions][cli]") {
  TempDir dir;
  const std::string db = (dir / "a.db").string();
  CHECK(anemone::test::run_anemone({"--db", db, "simulate", "--plan", "transit"}).exit_code == 2);
  CHECK(anemone::test::run_anemone({"--db", db, "simulate", "--plan", "transect", "--mission", "x"})
            .exit_code == 2);
  CHECK(anemone::test::run_anemone({"--db", db, "simulate", "--plan", "transit", "--mission", "x",
                                    "--csv", (dir / "c").string()})
            .exit_code == 2);
  const auto r = anemone::test::run_anemone(
      {"--db", db, "simulate", "--plan", "transit", "--udp", "localhost"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("HOST:PORT") != std::string::npos);
}

TEST_CASE("anemone simulate --udp streams to a real socket and --csv writes the files",
          "[sample_missions][cli][udp]") {
  UdpCollector collector;
  const auto r = anemone::test::run_anemone(
      {"simulate", "--plan", "approach", "--seed", "5", "--duration", "6", "--udp",
       "127.0.0.1:" + std::to_string(collector.port()), "--speed", "0", "--json"});
  collector.stop();
  REQUIRE(r.exit_code == 0);
  sm::SimulationOptions o;
  o.seed = 5;
  o.duration_s = 6.0;
  const auto m = sm::simulate_plan(sm::PlanKind::Approach, o);
  check_lines_match(lines_of(collector.datagrams()), m);
  CHECK(nlohmann::json::parse(r.out)["udp"]["lines"] == 420);

  TempDir dir;
  const auto c = anemone::test::run_anemone({"simulate", "--plan", "approach", "--seed", "5",
                                             "--duration", "6", "--csv", dir.path().string()});
  REQUIRE(c.exit_code == 0);
  TempDir lib;
  sm::write_csv(m, lib.path());
  for (const char* f : {"control.csv", "state.csv", "mapping.toml"}) {
    CHECK((anemone::test::read_file(dir / f) == anemone::test::read_file(lib / f)));
  }
}
