// THE SIGKILL TEST, and its clean counterpart: the real `anemone record` binary as a child
// process, real UDP datagrams on loopback, then `anemone check --recover` and
// PRAGMA integrity_check, and what was stored counted against what was sent. Then replays: the
// simulator at 20 times real time into a real recorder, and a log read at once from --stdin,
// keep the vehicle's timeline.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sched.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <thread>

#include "anemone/logger/store.hpp"
#include "anemone/schema/database.hpp"
#include "support.hpp"

using anemone::logger::MissionState;
using anemone::logger::MissionStore;
using anemone::schema::Database;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

namespace {

// A recorder process whose stderr goes to a file, so that it never blocks on a full pipe.
class RecorderProcess {
 public:
  // With `wait_listening` false the constructor returns right after the fork (port() is 0).
  RecorderProcess(const anemone::test::TempDir& dir, const std::filesystem::path& db,
                  const std::string& mission = "m", bool wait_listening = true)
      : err_path_(dir / "record.err") {
    std::vector<std::string> args = {
        anemone::test::anemone_binary().string(),
        "--db",
        db.string(),
        "record",
        "--mission",
        mission,
        "--config",
        (anemone::test::source_dir() / "sample_missions/vehicles/rov.toml").string(),
        "--udp",
        "127.0.0.1:0"};
    // A previous recorder's file must not be read as this one's first line.
    std::filesystem::remove(err_path_);
    pid_ = ::fork();
    REQUIRE(pid_ >= 0);
    if (pid_ == 0) {
      int err = ::open(err_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      int null = ::open("/dev/null", O_RDWR);
      ::dup2(null, 0);
      ::dup2(null, 1);
      ::dup2(err, 2);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    if (!wait_listening) return;
    // The documented contract: the first line on stderr is "listening on udp HOST:PORT".
    const auto deadline = Clock::now() + 20s;
    while (Clock::now() < deadline) {
      std::string err = anemone::test::read_file(err_path_);
      auto nl = err.find('\n');
      if (nl != std::string::npos) {
        const std::string prefix = "listening on udp 127.0.0.1:";
        INFO("recorder stderr: " << err);
        REQUIRE(err.compare(0, prefix.size(), prefix) == 0);
        port_ = static_cast<std::uint16_t>(std::stoi(err.substr(prefix.size(), nl)));
        return;
      }
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        FAIL("the recorder exited early: " << err);
      }
      std::this_thread::sleep_for(10ms);
    }
    FAIL("the recorder printed no address within 20 s");
  }
  ~RecorderProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  std::uint16_t port() const { return port_; }
  pid_t pid() const { return pid_; }
  void signal(int sig) { REQUIRE(::kill(pid_, sig) == 0); }
  // Waits for the process; returns its wait status and resource usage.
  int wait(rusage* usage) {
    int status = 0;
    REQUIRE(::wait4(pid_, &status, 0, usage) == pid_);
    pid_ = -1;
    return status;
  }
  std::string stderr_text() const { return anemone::test::read_file(err_path_); }

 private:
  std::filesystem::path err_path_;
  pid_t pid_ = -1;
  std::uint16_t port_ = 0;
};

class Sender {
 public:
  explicit Sender(std::uint16_t port) : fd_(::socket(AF_INET, SOCK_DGRAM, 0)) {
    to_.sin_family = AF_INET;
    to_.sin_port = htons(port);
    to_.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  }
  ~Sender() { ::close(fd_); }
  void send(const std::string& d) {
    REQUIRE(::sendto(fd_, d.data(), d.size(), 0, reinterpret_cast<const sockaddr*>(&to_),
                     sizeof to_) == static_cast<ssize_t>(d.size()));
  }

 private:
  int fd_;
  sockaddr_in to_{};
};

// One datagram per millisecond: a control line with its sequence number, and every other
// datagram also a state line (heading at 500 Hz, depth missing: stored as NaN).
std::string datagram(int seq) {
  std::string d = R"({"stream":"control","t":)" + std::to_string(1.0e9 + seq * 1e-3) +
                  R"(,"seq":)" + std::to_string(seq) + R"(,"tau_x":)" + std::to_string(seq) +
                  R"(,"tau_z":7.89,"tau_N":-0.19})";
  if (seq % 2 == 0) {
    d += "\n" + std::string(R"({"stream":"state","t":)") + std::to_string(1.0e9 + seq * 1e-3) +
         R"(,"seq":)" + std::to_string(seq / 2) + R"(,"heading":12.5})";
  }
  return d;
}

constexpr auto kPeriod = 1ms;

}  // namespace

TEST_CASE("a SIGKILL during traffic loses at most the last uncommitted batch, nothing twice",
          "[cli][record][slow]") {
  anemone::test::TempDir dir;
  const auto db_path = dir / "crash.db";
  RecorderProcess rec(dir, db_path);
  const pid_t child = rec.pid();
  Sender tx(rec.port());

  // Bound asserted: every missing sample was sent within the last 300 ms before the SIGKILL:
  // the 200 ms commit interval, plus 100 ms for the commit in flight (an fsync) and for
  // scheduling on a loaded machine.
  constexpr auto kBound = 300ms;
  constexpr int kSend = 3000;  // 3 s of traffic at 1000 datagrams/s
  std::vector<Clock::time_point> sent_at(kSend);
  nlohmann::json live_check;
  std::thread checker;
  const auto start = Clock::now();
  for (int seq = 0; seq < kSend; ++seq) {
    std::this_thread::sleep_until(start + seq * kPeriod);
    sent_at[static_cast<std::size_t>(seq)] = Clock::now();
    tx.send(datagram(seq));
    if (seq == 1000) {
      // While the recorder is alive and receiving, `check --recover` must leave it alone.
      checker = std::thread([&] {
        auto r =
            anemone::test::run_anemone({"--db", db_path.string(), "check", "--recover", "--json"});
        live_check = nlohmann::json::parse(r.out, nullptr, false);
        live_check["exit_code"] = r.exit_code;
        // Nor may `missions delete` take the mission from under it (it did, losing every
        // sample; found by a hostile-input probe).
        auto d = anemone::test::run_anemone(
            {"--db", db_path.string(), "missions", "delete", "m", "--yes"});
        live_check["delete_exit_code"] = d.exit_code;
        live_check["delete_err"] = d.err;
      });
    }
  }
  checker.join();
  const auto killed_at = Clock::now();
  rec.signal(SIGKILL);
  rusage usage{};
  int status = rec.wait(&usage);
  REQUIRE(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGKILL);

  INFO("check --recover while recording: " << live_check.dump());
  REQUIRE(live_check.is_object());
  CHECK(live_check["exit_code"] == 0);
  CHECK(live_check["recovered"].empty());
  REQUIRE(live_check["recording"].size() == 1);
  CHECK(live_check["recording"][0]["mission"] == "m");
  CHECK(live_check["recording"][0]["pid"] == child);
  CHECK(live_check["delete_exit_code"] == 1);
  CHECK(live_check["delete_err"].get<std::string>().find("being recorded by another process (pid " +
                                                         std::to_string(child) + ")") !=
        std::string::npos);

  {
    auto db = Database::open(db_path);
    CHECK(MissionStore(db).get_mission("m").state == MissionState::Recording);
  }
  auto r = anemone::test::run_anemone({"--db", db_path.string(), "check", "--recover", "--json"});
  INFO("check --recover after the kill: " << r.out << r.err);
  REQUIRE(r.exit_code == 0);
  auto after = nlohmann::json::parse(r.out);
  CHECK(after["ok"] == true);
  CHECK(after["recovered"] == nlohmann::json::array({"m"}));

  auto db = Database::open(db_path);
  CHECK(db.integrity_problems().empty());
  MissionStore store(db);
  auto m = store.get_mission("m");
  CHECK(m.state == MissionState::Recovered);
  auto control = store.find_stream(m.id, "control");
  REQUIRE(control);
  auto batch = store.read(control->id);
  const auto stored = static_cast<std::int64_t>(batch.size());
  REQUIRE(batch.seq.size() == batch.size());
  // Nothing twice, nothing out of order, no hole: the stored samples are exactly seq 0..k-1.
  for (std::int64_t i = 0; i < stored; ++i) {
    REQUIRE(batch.seq[static_cast<std::size_t>(i)] == i);
    REQUIRE(batch.value(static_cast<std::size_t>(i), 0) == static_cast<double>(i));
  }
  const std::int64_t lost = kSend - stored;
  const double first_lost_age_ms = lost > 0
                                       ? std::chrono::duration<double, std::milli>(
                                             killed_at - sent_at[static_cast<std::size_t>(stored)])
                                             .count()
                                       : 0.0;
  const double bound_ms = std::chrono::duration<double, std::milli>(kBound).count();
  const double cpu = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                     static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec) * 1e-6;
  WARN("SIGKILL test: sent " << kSend << " control samples, stored " << stored << ", lost " << lost
                             << "; the oldest lost one was sent " << first_lost_age_ms
                             << " ms before the kill (bound asserted: " << bound_ms
                             << " ms); recorder CPU " << cpu << " s");
  CHECK(stored > 0);
  CHECK(stored <= kSend);
  CHECK(first_lost_age_ms <= bound_ms);
  auto state = store.find_stream(m.id, "state");
  REQUIRE(state);
  auto s = store.read(state->id);
  for (std::size_t i = 0; i < s.size(); ++i) REQUIRE(s.seq[i] == static_cast<std::int64_t>(i));
  // Both lines of a datagram are committed in the same transaction.
  CHECK(static_cast<std::int64_t>(s.size()) == (stored + 1) / 2);
  CHECK(store.gaps(m.id).empty());  // loopback dropped nothing the recorder saw
}

// The soak loop (docs/RELIABILITY.md, "Recording"): SIGKILLs at random moments of short
// recordings under UDP load, one database across all of them as on a vessel that reboots, each
// kill followed by `check --recover` and PRAGMA integrity_check. CI runs 10 kills;
// scripts/soak.sh sets ANEMONE_SOAK_RECORDER_KILLS (and ANEMONE_SOAK_SEED to replay a run).
TEST_CASE("random SIGKILLs of recordings under UDP load lose at most the last batch each",
          "[cli][record][soak][slow]") {
  const int kills = anemone::test::env_count("ANEMONE_SOAK_RECORDER_KILLS", 10);
  const auto seed = static_cast<std::uint32_t>(
      anemone::test::env_count("ANEMONE_SOAK_SEED", static_cast<int>(std::random_device{}() >> 1)));
  std::mt19937 rng(seed);
  INFO("ANEMONE_SOAK_SEED=" << seed);
  anemone::test::TempDir dir;
  const auto db_path = dir / "soak.db";
  constexpr double kBoundMs = 300.0;         // as in the single SIGKILL test above
  std::map<std::string, std::int64_t> kept;  // mission -> control samples stored
  double largest_loss_ms = 0.0;              // of data: lost datagrams x 1 ms of vehicle time each
  double largest_age_ms = 0.0;               // wall time from the oldest lost datagram to the kill
  int early = 0;
  for (int k = 0; k < kills; ++k) {
    const std::string mission = "m" + std::to_string(k);
    INFO("kill " << k << " of mission " << mission);
    // One kill in five lands while the recorder starts (opening, migrating, creating).
    const bool starting = std::uniform_int_distribution<int>(0, 4)(rng) == 0;
    std::int64_t sent = 0;
    Clock::time_point killed_at;
    std::vector<Clock::time_point> sent_at;
    {
      RecorderProcess rec(dir, db_path, mission, !starting);
      if (starting) {
        ++early;
        std::this_thread::sleep_for(
            std::chrono::microseconds(std::uniform_int_distribution<int>(0, 40000)(rng)));
      } else {
        Sender tx(rec.port());
        const int send = std::uniform_int_distribution<int>(50, 1500)(rng);  // 1 ms each
        sent_at.resize(static_cast<std::size_t>(send));
        const auto start = Clock::now();
        for (int seq = 0; seq < send; ++seq) {
          std::this_thread::sleep_until(start + seq * kPeriod);
          sent_at[static_cast<std::size_t>(seq)] = Clock::now();
          tx.send(datagram(seq));
        }
        sent = send;
      }
      killed_at = Clock::now();
      rec.signal(SIGKILL);
      int status = rec.wait(nullptr);
      if (!WIFSIGNALED(status)) FAIL("the recorder exited by itself: " << rec.stderr_text());
    }
    std::error_code ec;
    if (!std::filesystem::exists(db_path) || std::filesystem::file_size(db_path, ec) == 0) {
      // Killed before the database file was created, or after SQLite created it and before it
      // wrote its first page: nothing to lose (`check` refuses an empty file as no database;
      // the next recorder makes it one).
      REQUIRE(starting);
      continue;
    }
    auto r = anemone::test::run_anemone({"--db", db_path.string(), "check", "--recover", "--json"});
    INFO("check --recover: " << r.out << r.err);
    REQUIRE(r.exit_code == 0);
    REQUIRE(nlohmann::json::parse(r.out)["ok"] == true);

    auto db = Database::open(db_path);
    REQUIRE(db.integrity_problems().empty());
    MissionStore store(db);
    // Every earlier mission is still there, recovered, with every sample it had.
    for (const auto& [name, samples] : kept) {
      auto m = store.get_mission(name);
      CHECK(m.state == MissionState::Recovered);
      auto control = store.find_stream(m.id, "control");
      CHECK((control ? control->samples : 0) == samples);
    }
    std::optional<anemone::logger::MissionInfo> m;
    for (const auto& info : store.list_missions()) {
      if (info.meta.name == mission) m = info;
    }
    if (!m) {
      REQUIRE(starting);  // killed before the mission was created: nothing to lose
      continue;
    }
    CHECK(m->state == MissionState::Recovered);
    auto control = store.find_stream(m->id, "control");
    std::int64_t stored = 0;
    if (control) {
      auto batch = store.read(control->id);
      stored = static_cast<std::int64_t>(batch.size());
      for (std::int64_t i = 0; i < stored; ++i) {
        REQUIRE(batch.seq[static_cast<std::size_t>(i)] == i);  // nothing twice, no hole
      }
    }
    kept[mission] = stored;
    REQUIRE(stored <= sent);
    if (stored < sent) {
      largest_loss_ms = std::max(largest_loss_ms, static_cast<double>(sent - stored));
      const double age = std::chrono::duration<double, std::milli>(
                             killed_at - sent_at[static_cast<std::size_t>(stored)])
                             .count();
      largest_age_ms = std::max(largest_age_ms, age);
      CHECK(age <= kBoundMs);
    }
  }
  std::printf(
      "soak recorder: %d SIGKILLs (%d while starting), seed %u: largest loss %.0f ms of data, "
      "oldest lost datagram sent %.1f ms before its kill (bound %.0f ms); integrity ok after "
      "each\n",
      kills, early, seed, largest_loss_ms, largest_age_ms, kBoundMs);
  std::fflush(stdout);
}

TEST_CASE("a SIGTERM stops the recorder with every sample committed and the mission closed",
          "[cli][record][slow]") {
  anemone::test::TempDir dir;
  const auto db_path = dir / "clean.db";
  RecorderProcess rec(dir, db_path);
  Sender tx(rec.port());
  constexpr int kSend = 3000;  // 3 s at 1000 datagrams/s, 1500 samples/s in two streams
  const auto start = Clock::now();
  for (int seq = 0; seq < kSend; ++seq) {
    std::this_thread::sleep_until(start + seq * kPeriod);
    tx.send(datagram(seq));
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  tx.send("garbage that must not matter");
  rec.signal(SIGTERM);
  rusage usage{};
  int status = rec.wait(&usage);
  INFO(rec.stderr_text());
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  const double cpu = usage.ru_utime.tv_sec + usage.ru_utime.tv_usec * 1e-6 + usage.ru_stime.tv_sec +
                     usage.ru_stime.tv_usec * 1e-6;
  WARN("clean stop: " << kSend << " datagrams (" << kSend * 3 / 2 << " samples) in " << seconds
                      << " s; recorder CPU " << cpu << " s = " << 100 * cpu / seconds
                      << " % of one core");
  // A few thousand samples per second must cost little: well under half a core.
  CHECK(cpu / seconds < 0.5);
  CHECK(rec.stderr_text().find("closed mission 'm' (signal SIGTERM)") != std::string::npos);

  auto db = Database::open(db_path);
  CHECK(db.integrity_problems().empty());
  MissionStore store(db);
  auto m = store.get_mission("m");
  CHECK(m.state == MissionState::Closed);
  CHECK(store.find_stream(m.id, "control")->samples == kSend);
  CHECK(store.find_stream(m.id, "state")->samples == kSend / 2);
  auto r = anemone::test::run_anemone({"--db", db_path.string(), "check", "--recover", "--json"});
  CHECK(nlohmann::json::parse(r.out)["recovered"].empty());
}

namespace {

// Runs the binary with stdin from `input` and stderr to a file; returns the exit status.
int run_with_stdin(const anemone::test::TempDir& dir, std::vector<std::string> args,
                   const std::filesystem::path& input, std::string& err) {
  args.insert(args.begin(), anemone::test::anemone_binary().string());
  auto err_path = dir / "run.err";
  pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    int in = ::open(input.c_str(), O_RDONLY);
    int null = ::open("/dev/null", O_WRONLY);
    int e = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(in, 0);
    ::dup2(null, 1);
    ::dup2(e, 2);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  err = anemone::test::read_file(err_path);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace

TEST_CASE("record reads --stdin and an --nmea file to their end, then closes the mission",
          "[cli][record]") {
  anemone::test::TempDir dir;
  const auto db = (dir / "a.db").string();
  const auto rov = (anemone::test::source_dir() / "sample_missions/vehicles/rov.toml").string();
  std::string lines;
  for (int i = 0; i < 20; ++i) lines += datagram(i) + "\n";
  anemone::test::write_file(dir / "lines.jsonl", lines + "not json\n");
  std::string err;
  int rc = run_with_stdin(dir, {"--db", db, "record", "--mission", "s", "--config", rov, "--stdin"},
                          dir / "lines.jsonl", err);
  INFO(err);
  REQUIRE(rc == 0);
  CHECK(err.find("closed mission 's' (end of input): 30 samples") != std::string::npos);
  CHECK(err.find("1 bad inputs") != std::string::npos);

  // $YXXDR,D,12.3,M,DEPTH*hh and $HEHDT,... with their checksums, one with a wrong one.
  auto nmea = [](const std::string& body) {
    unsigned sum = 0;
    for (char c : body) sum ^= static_cast<unsigned char>(c);
    char hex[3];
    std::snprintf(hex, sizeof hex, "%02X", sum);
    return "$" + body + "*" + hex + "\r\n";
  };
  anemone::test::write_file(dir / "nav.nmea", nmea("YXXDR,D,12.3,M,DEPTH") + nmea("HEHDT,90.5,T") +
                                                  "$HEHDT,91.0,T*00\r\n" + nmea("SDDPT,4.0,0.5"));
  rc = run_with_stdin(dir,
                      {"--db", db, "record", "--mission", "n", "--config", rov, "--nmea",
                       (dir / "nav.nmea").string(), "--json"},
                      "/dev/null", err);
  REQUIRE(rc == 0);
  auto database = Database::open(db);
  MissionStore store(database);
  auto m = store.get_mission("n");
  CHECK(m.state == MissionState::Closed);
  auto state = store.find_stream(m.id, "state");
  REQUIRE(state);
  CHECK_FALSE(state->spec.has_source_time);  // NMEA carries no source time
  CHECK(state->spec.source == "nmea");
  auto s = store.read(state->id);
  REQUIRE(s.size() == 2);  // XDR depth, HDT heading; the bad checksum and DPT are not depth
  CHECK(s.value(0, 0) == 12.3);
  CHECK(s.value(1, 1) == 90.5);
  CHECK_FALSE(store.find_stream(m.id, "control"));  // no empty streams
}

TEST_CASE("a replay at 20 times real time keeps the vehicle's timeline: duration, rates, time_s",
          "[cli][record][replay][slow]") {
  anemone::test::TempDir dir;
  const auto db = dir / "replay.db";
  RecorderProcess rec(dir, db, "transit");
  auto sim = anemone::test::run_anemone({"simulate", "--plan", "transit", "--udp",
                                         "127.0.0.1:" + std::to_string(rec.port()), "--speed", "20",
                                         "--json"});
  INFO(sim.err);
  REQUIRE(sim.exit_code == 0);
  const auto plan = nlohmann::json::parse(sim.out);
  const double duration = plan["duration_s"].get<double>();
  rec.signal(SIGINT);
  rusage usage{};
  int status = rec.wait(&usage);
  INFO(rec.stderr_text());
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);

  // The plan's 168 s at 50 and 20 Hz, although everything arrived within about 8.4 s.
  auto show =
      anemone::test::run_anemone({"--db", db.string(), "missions", "show", "transit", "--json"});
  REQUIRE(show.exit_code == 0);
  const auto m = nlohmann::json::parse(show.out);
  INFO(m.dump(1));
  CHECK(m["timeline"] == "source");
  CHECK(m["duration_s"].get<double>() == Approx(duration).margin(0.1));
  REQUIRE(m["streams"].size() == 2);
  for (const auto& s : m["streams"]) {
    const double want = s["name"] == "control" ? 50.0 : 20.0;
    CHECK(s["rate_hz"].get<double>() == Approx(want).epsilon(0.01));
    CHECK(s["start_s"].get<double>() == Approx(0.0).margin(0.06));
  }

  // After sync, time_s counts from 0 (the first sample) to the plan's end, offsets 0.
  auto sync = anemone::test::run_anemone(
      {"--db", db.string(), "sync", "--mission", "transit", "--rate", "10", "--json"});
  INFO(sync.err);
  REQUIRE(sync.exit_code == 0);
  const auto ds = nlohmann::json::parse(sync.out);
  CHECK(ds["timeline"] == "source");
  REQUIRE(!ds["segments"].empty());
  CHECK(ds["segments"].front()["start_s"].get<double>() == Approx(0.0).margin(0.1 + 1e-9));
  CHECK(ds["segments"].back()["end_s"].get<double>() == Approx(duration).margin(0.2));
  for (const auto& c : ds["clocks"]) CHECK(c["offset_s"].get<double>() == 0.0);
}

TEST_CASE("a log read at once through --stdin keeps the vehicle's timeline",
          "[cli][record][replay]") {
  anemone::test::TempDir dir;
  const auto db = (dir / "a.db").string();
  const auto rov = (anemone::test::source_dir() / "sample_missions/vehicles/rov.toml").string();
  // 30 s of vehicle time (datagram(seq) is stamped seq ms after its epoch), 1 line every 10 ms.
  std::string lines;
  for (int i = 0; i < 30000; i += 10) lines += datagram(i) + "\n";
  anemone::test::write_file(dir / "lines.jsonl", lines);
  std::string err;
  int rc = run_with_stdin(dir, {"--db", db, "record", "--mission", "s", "--config", rov, "--stdin"},
                          dir / "lines.jsonl", err);
  INFO(err);
  REQUIRE(rc == 0);
  auto show = anemone::test::run_anemone({"--db", db, "missions", "show", "s", "--json"});
  REQUIRE(show.exit_code == 0);
  const auto m = nlohmann::json::parse(show.out);
  INFO(m.dump(1));
  CHECK(m["timeline"] == "source");
  CHECK(m["duration_s"].get<double>() == Approx(29.99).margin(1e-6));
  CHECK(m["streams"][0]["rate_hz"].get<double>() == Approx(100.0).epsilon(1e-6));
}

// ---- Disk full and read-only storage (docs/RELIABILITY.md) -----------------------------------
// As root, chmod does not make a file read-only and nothing fills a large disk quickly, so these
// tests give the database its own small tmpfs or a read-only bind mount. They need a private
// mount namespace (unshare(CLONE_NEWNS), as `unshare -m`): this test process enters one, so the
// mounts are invisible to the rest of the machine and vanish with the process.
namespace {

// Enters a private mount namespace once; "" when done, else why it is not permitted.
const std::string& mount_namespace_refusal() {
  static const std::string why = [] {
    if (::unshare(CLONE_NEWNS) != 0)
      return "unshare(CLONE_NEWNS): " + std::string(std::strerror(errno));
    if (::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0) {
      return "making / private: " + std::string(std::strerror(errno));
    }
    return std::string();
  }();
  return why;
}

// A mount undone (lazily) on destruction, before the TempDir that holds it is removed.
class Mount {
 public:
  Mount(const std::filesystem::path& target, const char* source, const char* type,
        unsigned long flags, const char* data)
      : target_(target) {
    std::filesystem::create_directories(target);
    if (::mount(source, target.c_str(), type, flags, data) != 0) error_ = std::strerror(errno);
  }
  ~Mount() {
    if (error_.empty()) ::umount2(target_.c_str(), MNT_DETACH);
  }
  Mount(const Mount&) = delete;
  Mount& operator=(const Mount&) = delete;
  const std::string& error() const { return error_; }

 private:
  std::filesystem::path target_;
  std::string error_;
};

// Writes zeros into `path` until the file system is full; returns the bytes written.
std::int64_t fill(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  REQUIRE(fd >= 0);
  const std::string chunk(4096, '\0');
  std::int64_t n = 0;
  while (true) {
    const ssize_t w = ::write(fd, chunk.data(), chunk.size());
    if (w <= 0) break;
    n += w;
  }
  ::close(fd);
  return n;
}

std::int64_t control_samples(const std::filesystem::path& db_path, const std::string& mission,
                             bool read_only) {
  anemone::schema::OpenOptions options;
  options.read_only = read_only;
  auto db = Database::open(db_path, options);
  CHECK(db.integrity_problems().empty());
  MissionStore store(db);
  auto m = store.get_mission(mission);
  auto control = store.find_stream(m.id, "control");
  if (!control) return 0;
  auto batch = store.read(control->id);
  for (std::size_t i = 0; i < batch.size(); ++i) {
    REQUIRE(batch.seq[i] == static_cast<std::int64_t>(i));  // every committed sample, in order
  }
  return static_cast<std::int64_t>(batch.size());
}

}  // namespace

TEST_CASE("a full disk stops the recording with a clear message and keeps what was committed",
          "[cli][record][storage][slow]") {
  if (!mount_namespace_refusal().empty()) {
    WARN("SKIPPED: no private mount namespace here (" << mount_namespace_refusal() << ")");
    return;
  }
  anemone::test::TempDir dir;
  Mount tmpfs(dir / "small", "tmpfs", "tmpfs", 0, "size=4m");
  if (!tmpfs.error().empty()) {
    WARN("SKIPPED: cannot mount a tmpfs (" << tmpfs.error() << ")");
    return;
  }
  const auto db_path = dir / "small" / "a.db";
  RecorderProcess rec(dir, db_path);
  Sender tx(rec.port());
  int seq = 0;
  auto send_for = [&](std::chrono::milliseconds span) {
    const auto start = Clock::now();
    for (int i = 0; Clock::now() - start < span; ++i, ++seq) {
      std::this_thread::sleep_until(start + i * kPeriod);
      tx.send(datagram(seq));
    }
  };
  send_for(1000ms);
  const std::int64_t before = control_samples(db_path, "m", true);
  REQUIRE(before > 0);
  const std::int64_t filled = fill(dir / "small" / "filler");
  INFO("filler: " << filled << " bytes");
  // The recorder must notice and end by itself; 10 s of traffic at most.
  int status = 0;
  const auto deadline = Clock::now() + 10s;
  bool exited = false;
  while (!exited && Clock::now() < deadline) {
    send_for(50ms);
    exited = ::waitpid(rec.pid(), &status, WNOHANG) == rec.pid();
  }
  REQUIRE(exited);
  const std::string err = rec.stderr_text();
  INFO(err);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) != 0);
  CHECK(err.find("recording stopped: the database cannot be written") != std::string::npos);
  CHECK(err.find("full") != std::string::npos);

  // Still full: what was committed reads back, whole.
  const std::int64_t kept = control_samples(db_path, "m", true);
  CHECK(kept >= before);
  // Space freed: check --recover closes the mission, nothing lost.
  std::filesystem::remove(dir / "small" / "filler");
  auto r = anemone::test::run_anemone({"--db", db_path.string(), "check", "--recover", "--json"});
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(nlohmann::json::parse(r.out)["recovered"] == nlohmann::json::array({"m"}));
  CHECK(control_samples(db_path, "m", false) == kept);
  WARN("disk full: " << before << " samples committed before the tmpfs was filled, " << kept
                     << " kept in all; the recorder said: "
                     << err.substr(err.rfind("recording stopped")));
}

TEST_CASE("a read-only database is refused with a clear message and left untouched",
          "[cli][record][storage]") {
  if (!mount_namespace_refusal().empty()) {
    WARN("SKIPPED: no private mount namespace here (" << mount_namespace_refusal() << ")");
    return;
  }
  anemone::test::TempDir dir;
  const auto folder = dir / "ro";
  std::filesystem::create_directories(folder);
  const auto db_path = folder / "a.db";
  REQUIRE(anemone::test::run_anemone({"--db", db_path.string(), "simulate", "--plan", "transit",
                                      "--mission", "a", "--duration", "5"})
              .exit_code == 0);
  const std::int64_t before = control_samples(db_path, "a", false);
  REQUIRE(before > 0);
  // Checkpointed and closed: the file alone holds the database.
  const std::string bytes = anemone::test::read_file(db_path);

  Mount bind(folder, folder.c_str(), nullptr, MS_BIND, nullptr);
  REQUIRE(bind.error().empty());
  Mount ro(folder, nullptr, nullptr, MS_REMOUNT | MS_BIND | MS_RDONLY, nullptr);
  if (!ro.error().empty()) {
    WARN("SKIPPED: cannot remount read-only (" << ro.error() << ")");
    return;
  }
  const auto rov = (anemone::test::source_dir() / "sample_missions/vehicles/rov.toml").string();
  auto r = anemone::test::run_anemone({"--db", db_path.string(), "record", "--mission", "b",
                                       "--config", rov, "--udp", "127.0.0.1:0"});
  INFO(r.err);
  CHECK(r.exit_code != 0);
  CHECK(r.err.find("read-only") != std::string::npos);
  // Readable as it was, and not a byte changed.
  auto show = anemone::test::run_anemone({"--db", db_path.string(), "missions", "--json"});
  INFO(show.err);
  CHECK(show.exit_code == 0);
  CHECK(control_samples(db_path, "a", true) == before);
  CHECK(anemone::test::read_file(db_path) == bytes);
  WARN("read-only: record said: " << r.err);
}
