// The recorder with real UDP sockets on 127.0.0.1: one thread runs Recorder::run(), the test
// thread sends datagrams and stops it through a pipe (as StopSignals' signalfd would).
#include <catch2/catch.hpp>
#include <cstdint>
#include <limits>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "anemone/logger/recorder.hpp"
#include "anemone/logger/udp_source.hpp"
#include "support.hpp"

using namespace anemone::logger;
using anemone::schema::Database;
using anemone::schema::OpenOptions;
using Catch::Matchers::Contains;
using namespace std::chrono_literals;

namespace {

VehicleConfig rov() {
  return load_vehicle_config(anemone::test::source_dir() / "sample_missions/vehicles/rov.toml");
}

class Sender {
 public:
  explicit Sender(std::uint16_t port) : fd_(::socket(AF_INET, SOCK_DGRAM, 0)) {
    to_.sin_family = AF_INET;
    to_.sin_port = htons(port);
    to_.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  }
  ~Sender() { ::close(fd_); }
  void send(const std::string& datagram) {
    ssize_t n = ::sendto(fd_, datagram.data(), datagram.size(), 0,
                         reinterpret_cast<const sockaddr*>(&to_), sizeof to_);
    REQUIRE(n == static_cast<ssize_t>(datagram.size()));
  }

 private:
  int fd_;
  sockaddr_in to_{};
};

std::string control_line(int seq, double t = 1000.0) {
  return R"({"stream":"control","t":)" + std::to_string(t + seq * 0.02) + R"(,"seq":)" +
         std::to_string(seq) + R"(,"tau_x":)" + std::to_string(seq) +
         R"(,"tau_z":1.5,"tau_N":-0.5})";
}

// A recorder on `db_path` with one UDP source, run in a thread until stop().
class LiveRecorder {
 public:
  LiveRecorder(const std::filesystem::path& db_path, const VehicleConfig& config,
               RecorderOptions options)
      : db_(Database::open(db_path, full_sync())), config_(config) {
    auto udp = std::make_unique<UdpSource>(UdpEndpoint{"127.0.0.1", 0}, config_);
    port_ = udp->port();
    recorder_ = std::make_unique<Recorder>(db_, config_, std::move(options));
    recorder_->add_source(std::move(udp));
    REQUIRE(::pipe(stop_) == 0);
    thread_ = std::thread([this] {
      try {
        summary_ = recorder_->run(stop_[0], [] { return std::string("test stop"); });
      } catch (const std::exception& e) {
        error_ = e.what();
      }
    });
  }
  ~LiveRecorder() {
    if (thread_.joinable()) stop();
    ::close(stop_[0]);
    ::close(stop_[1]);
  }
  std::uint16_t port() const { return port_; }
  const MissionInfo& mission() const { return recorder_->mission(); }
  RecorderSummary stop() {
    // Loopback delivery is immediate, but give the recorder a moment to drain its socket the
    // normal way before the stop (the stop path drains as well).
    std::this_thread::sleep_for(50ms);
    char byte = 1;
    REQUIRE(::write(stop_[1], &byte, 1) == 1);
    thread_.join();
    REQUIRE(error_.empty());
    return summary_;
  }
  static OpenOptions full_sync() {
    OpenOptions o;
    o.full_sync = true;
    return o;
  }

 private:
  Database db_;
  VehicleConfig config_;
  std::uint16_t port_ = 0;
  std::unique_ptr<Recorder> recorder_;
  int stop_[2] = {-1, -1};
  std::thread thread_;
  RecorderSummary summary_;
  std::string error_;
};

RecorderOptions options(const std::string& mission) {
  RecorderOptions o;
  o.meta.name = mission;
  o.status_format = StatusFormat::None;
  return o;
}

std::int64_t stored(const std::filesystem::path& db_path, const std::string& mission,
                    const std::string& stream) {
  auto db = Database::open(db_path);
  MissionStore store(db);
  auto m = store.get_mission(mission);
  auto s = store.find_stream(m.id, stream);
  return s ? s->samples : 0;
}

}  // namespace

TEST_CASE("good lines are recorded while malformed lines and unknown names are counted",
          "[logger][recorder]") {
  anemone::test::TempDir dir;
  auto db_path = dir / "a.db";
  RecorderSummary summary;
  {
    LiveRecorder rec(db_path, rov(), options("m"));
    Sender tx(rec.port());
    tx.send(control_line(0) + "\n" + control_line(1));
    tx.send("not json\n{\"stream\":\"control\",\"t\":1,\"tau_x\":\"oops\"}");
    tx.send(R"({"stream":"sonar","range":2})");
    tx.send(R"({"stream":"state","t":1000.5,"heading":90.5,"roll":1})");
    tx.send(R"({"stream":"control","tau_x":1})");  // control declares source time: no t
    tx.send(std::string("\x00\x01\x02\xff", 4));
    tx.send(control_line(2));
    summary = rec.stop();
  }
  CHECK(summary.state == MissionState::Closed);
  CHECK(summary.stop_reason == "test stop");
  CHECK(summary.input.datagrams == 7);
  CHECK(summary.input.malformed == 3);
  CHECK(summary.input.unknown_stream == 1);
  CHECK(summary.input.unknown_channel == 1);
  CHECK(summary.input.missing_time == 1);
  auto db = Database::open(db_path);
  MissionStore store(db);
  auto m = store.get_mission("m");
  CHECK(m.state == MissionState::Closed);
  auto control = store.find_stream(m.id, "control");
  REQUIRE(control);
  CHECK(control->spec.has_source_time);
  CHECK(control->spec.source == "udp");
  auto batch = store.read(control->id);
  REQUIRE(batch.size() == 3);
  CHECK(batch.seq == std::vector<std::int64_t>{0, 1, 2});
  CHECK(batch.value(2, 0) == 2.0);
  CHECK(std::llabs(batch.src_ns[1] - 1000'020'000'000) < 1000);
  auto state = store.find_stream(m.id, "state");
  REQUIRE(state);
  auto s = store.read(state->id);
  REQUIRE(s.size() == 1);
  CHECK(std::isnan(s.value(0, 0)));  // depth absent from the line
  CHECK(s.value(0, 1) == 90.5);
}

TEST_CASE("oversized datagrams are counted and dropped whole, and recording goes on",
          "[logger][recorder]") {
  anemone::test::TempDir dir;
  RecorderSummary summary;
  {
    LiveRecorder rec(dir / "a.db", rov(), options("m"));
    Sender tx(rec.port());
    tx.send(control_line(0));
    // Valid lines inside: a truncated read must not store the part that fitted.
    std::string big;
    for (int i = 1; big.size() <= kMaxLineBytes; ++i) big += control_line(100 + i) + "\n";
    tx.send(big);
    tx.send(std::string(60000, 'x'));
    tx.send(std::string(kMaxLineBytes, ' '));  // exactly the limit: accepted (blank)
    tx.send(control_line(1));
    summary = rec.stop();
  }
  CHECK(summary.input.oversized == 2);
  CHECK(summary.input.datagrams == 5);
  CHECK(summary.streams[0].samples == 2);
  CHECK(stored(dir / "a.db", "m", "control") == 2);
}

TEST_CASE("a bounded flood of garbage neither stops the recorder nor loses later good lines",
          "[logger][recorder]") {
  anemone::test::TempDir dir;
  constexpr int kGarbage = 10000;  // datagrams, sent within about a second
  RecorderSummary summary;
  const auto started = std::chrono::steady_clock::now();
  {
    LiveRecorder rec(dir / "a.db", rov(), options("m"));
    Sender tx(rec.port());
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> byte(0, 255), length(1, 1400);
    for (int i = 0; i < kGarbage; ++i) {
      std::string g(static_cast<std::size_t>(length(rng)), '\0');
      for (auto& c : g) c = static_cast<char>(byte(rng));
      if (i % 3 == 0) g = "{\"stream\":\"control\",\"t\":" + g;  // almost JSON
      tx.send(g);
      if (i % 50 == 49) std::this_thread::sleep_for(1ms);  // about 50k datagrams/s at most
    }
    // A probe line, processed after every garbage datagram still queued: once it is stored,
    // the backlog is gone and the good lines cannot meet a full socket queue.
    tx.send(control_line(0));
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (stored(dir / "a.db", "m", "control") == 0) {
      REQUIRE(std::chrono::steady_clock::now() < deadline);
      std::this_thread::sleep_for(20ms);
    }
    for (int i = 1; i <= 100; ++i) tx.send(control_line(i));
    summary = rec.stop();
  }
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  INFO("garbage datagrams received by the recorder: " << summary.input.datagrams - 101);
  CHECK(elapsed < 30.0);
  CHECK(summary.state == MissionState::Closed);
  CHECK(summary.streams[0].samples == 101);
  CHECK(summary.input.samples == 101);
  CHECK(summary.input.bad() >= summary.input.datagrams - 101);  // every garbage one counted
  CHECK(stored(dir / "a.db", "m", "control") == 101);
}

TEST_CASE("a gap in sequence numbers is recorded as a drop with the number lost",
          "[logger][recorder]") {
  anemone::test::TempDir dir;
  RecorderSummary summary;
  {
    LiveRecorder rec(dir / "a.db", rov(), options("m"));
    Sender tx(rec.port());
    for (int seq : {0, 1, 2, 6, 7, 5, 8, 20}) tx.send(control_line(seq));
    summary = rec.stop();
  }
  CHECK(summary.streams[0].samples == 8);
  CHECK(summary.streams[0].drops == 2);
  CHECK(summary.streams[0].lost == 3 + 11);
  CHECK(summary.streams[0].late == 1);  // 5 after 7
  auto db = Database::open(dir / "a.db");
  MissionStore store(db);
  auto m = store.get_mission("m");
  auto gaps = store.gaps(m.id);
  REQUIRE(gaps.size() == 2);
  CHECK(gaps[0].kind == GapKind::Drop);
  CHECK(gaps[0].lost == 3);
  CHECK(gaps[1].lost == 11);
  CHECK(gaps[0].stream_id == store.find_stream(m.id, "control")->id);
  CHECK(gaps[0].end_ns >= gaps[0].start_ns);
}

TEST_CASE("sequence numbers at the ends of int64 are counted without overflow",
          "[logger][recorder]") {
  // A datagram's seq is untrusted: any int64. Jumps across the whole range saturate the counts
  // (UBSan, in CI's sanitizer run, reports any signed overflow here).
  anemone::test::TempDir dir;
  RecorderSummary summary;
  const std::int64_t max = std::numeric_limits<std::int64_t>::max();
  const std::int64_t min = std::numeric_limits<std::int64_t>::min();
  {
    LiveRecorder rec(dir / "a.db", rov(), options("m"));
    Sender tx(rec.port());
    auto line = [](std::int64_t seq) {
      return R"({"stream":"control","t":1000.5,"seq":)" + std::to_string(seq) +
             R"(,"tau_x":1,"tau_z":1.5,"tau_N":-0.5})";
    };
    for (std::int64_t seq : {min, max, max, min, min + 2, max}) tx.send(line(seq));
    summary = rec.stop();
  }
  const auto& s = summary.streams[0];
  CHECK(s.samples == 6);
  // min -> max: ahead by more than int64 holds, a drop of int64's maximum; max again: late;
  // max -> min: a restart; min -> min + 2: a drop of 1; min + 2 -> max: a drop that saturates.
  CHECK(s.drops == 3);
  CHECK(s.late == 1);
  CHECK(s.restarts == 1);
  CHECK(s.lost == max);
}

TEST_CASE("samples are committed within the commit interval even when traffic stops",
          "[logger][recorder]") {
  anemone::test::TempDir dir;
  LiveRecorder rec(dir / "a.db", rov(), options("m"));
  Sender tx(rec.port());
  for (int i = 0; i < 3; ++i) tx.send(control_line(i));
  // No more traffic: the commit must come from the poll timeout, within 200 ms of the first
  // sample. 600 ms leaves room for a loaded machine.
  std::this_thread::sleep_for(600ms);
  CHECK(stored(dir / "a.db", "m", "control") == 3);
  {
    auto db = Database::open(dir / "a.db");
    CHECK(MissionStore(db).get_mission("m").state == MissionState::Recording);
  }
  auto summary = rec.stop();
  CHECK(summary.commits >= 1);
}

TEST_CASE("an existing mission is refused without append and extended with it",
          "[logger][recorder]") {
  anemone::test::TempDir dir;
  auto db_path = dir / "a.db";
  {
    LiveRecorder rec(db_path, rov(), options("m"));
    Sender tx(rec.port());
    tx.send(control_line(0));
    rec.stop();
  }
  {
    auto db = Database::open(db_path);
    auto config = rov();
    CHECK_THROWS_WITH(Recorder(db, config, options("m")), Contains("--append"));
  }
  auto again = options("m");
  again.append = true;
  {
    LiveRecorder rec(db_path, rov(), again);
    Sender tx(rec.port());
    tx.send(control_line(1));
    tx.send(R"({"stream":"state","t":1,"depth":2.5})");
    auto summary = rec.stop();
    CHECK(summary.state == MissionState::Closed);
  }
  CHECK(stored(db_path, "m", "control") == 2);
  CHECK(stored(db_path, "m", "state") == 1);
  // A config whose stream layout differs cannot extend the mission.
  auto db = Database::open(db_path);
  auto other = parse_vehicle_config(
      "[[streams]]\nname = \"control\"\nrole = \"control\"\nsource_time = true\n"
      "channels = [ { name = \"tau_x\" } ]\n",
      "other.toml");
  CHECK_THROWS_WITH(Recorder(db, other, again), Contains("has channels (tau_x, tau_z, tau_N)"));
}

TEST_CASE("a second recorder on a mission being recorded is refused by its lock",
          "[logger][recorder]") {
  anemone::test::TempDir dir;
  LiveRecorder rec(dir / "a.db", rov(), options("m"));
  auto db = Database::open(dir / "a.db");
  auto config = rov();
  auto again = options("m");
  again.append = true;
  CHECK_THROWS_WITH(
      Recorder(db, config, again),
      Contains("being recorded by another process (pid " + std::to_string(::getpid()) + ")"));
  CHECK(MissionLock::holder(dir / "a.db", rec.mission().id) == ::getpid());
  rec.stop();
  CHECK_FALSE(MissionLock::holder(dir / "a.db", rec.mission().id));
}

TEST_CASE("lines on a byte stream are recorded until its end, which closes the mission",
          "[logger][recorder]") {
  anemone::test::TempDir dir;
  auto db = Database::open(dir / "a.db", LiveRecorder::full_sync());
  auto config = rov();
  int p[2];
  REQUIRE(::pipe(p) == 0);
  std::string text;
  for (int i = 0; i < 500; ++i) text += control_line(i) + "\n";
  text += R"({"stream":"state","t":5,"depth":1.2})";  // unterminated last line
  std::thread writer([&] {
    std::size_t off = 0;
    while (off < text.size()) {
      auto n = ::write(p[1], text.data() + off, std::min<std::size_t>(777, text.size() - off));
      if (n <= 0) break;
      off += static_cast<std::size_t>(n);
    }
    ::close(p[1]);
  });
  auto o = options("m");
  o.source_label = "stdin";
  Recorder rec(db, config, o);
  rec.add_source(std::make_unique<LineStreamSource>(p[0], "stdin", config));
  auto summary = rec.run(-1);
  writer.join();
  ::close(p[0]);
  CHECK(summary.stop_reason == "end of input");
  CHECK(summary.state == MissionState::Closed);
  CHECK(summary.streams[0].samples == 500);
  CHECK(summary.streams[1].samples == 1);
  CHECK(stored(dir / "a.db", "m", "control") == 500);
  CHECK(MissionStore(db).find_stream(rec.mission().id, "control")->spec.source == "stdin");
}

TEST_CASE("recorder options out of range are refused with the reason", "[logger][recorder]") {
  auto o = options("m");
  o.commit_interval = 500ms;
  CHECK_THROWS_WITH(o.validate(), Contains("1 to 200 ms"));
  o = options("");
  CHECK_THROWS_WITH(o.validate(), Contains("--mission"));
}
