// The demo end to end: real recorder processes fed over loopback UDP by the simulator, then the
// rest of the pipeline, through the real binary.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "support.hpp"

using anemone::test::run_anemone;

TEST_CASE("demo --help shows the sample missions as a relative path, no build path",
          "[cli][demo]") {
  auto r = run_anemone({"demo", "--help"});
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("DIR=sample_missions") != std::string::npos);
  CHECK(r.out.find(anemone::test::source_dir().string()) == std::string::npos);
}

TEST_CASE("demo --out naming a file is refused before anything runs, and the file is kept",
          "[cli][demo]") {
  anemone::test::TempDir dir;
  const auto file = dir / "notes.txt";
  { std::ofstream(file) << "keep me\n"; }
  auto r = run_anemone({"demo", "--out", file.string(), "--quick"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("exists and is not a folder") != std::string::npos);
  CHECK(anemone::test::read_file(file) == "keep me\n");
}

TEST_CASE("a negative or oversized seed is refused, not wrapped to 2^64 - 1", "[cli][demo]") {
  anemone::test::TempDir dir;
  const auto db = (dir / "a.db").string();
  for (const char* seed : {"-1", "18446744073709551616", "1.5"}) {
    INFO(seed);
    auto r = run_anemone(
        {"--db", db, "simulate", "--plan", "transit", "--mission", "t", "--seed", seed});
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("expected a whole number from 0 to 18446744073709551615") !=
          std::string::npos);
    CHECK(run_anemone({"demo", "--out", (dir / "d").string(), "--seed", seed}).exit_code == 2);
  }
  CHECK_FALSE(std::filesystem::exists(dir / "a.db"));
}

namespace {

// One quick demo, run once for the test cases that read it (a run takes half a minute).
struct DemoRun {
  anemone::test::TempDir dir;
  std::filesystem::path out = dir / "demo";
  anemone::test::RunResult result;
  DemoRun() {
    // Run from a folder outside the checkout: the sample missions are found beside the binary.
    const auto cwd = std::filesystem::current_path();
    std::filesystem::current_path(dir.path());
    result = run_anemone({"demo", "--out", out.string(), "--quick"});
    std::filesystem::current_path(cwd);
  }
};

const DemoRun& demo_run() {
  static const DemoRun run;
  return run;
}

}  // namespace

TEST_CASE(
    "the demo records the missions flown under the autopilot live, simulates the sysid trial, "
    "trains on it and tests on the others",
    "[cli][demo][slow]") {
  const auto& out = demo_run().out;
  const auto& r = demo_run().result;
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto missions = run_anemone({"--db", (out / "anemone.db").string(), "missions", "--json"});
  REQUIRE(missions.exit_code == 0);
  auto j = nlohmann::json::parse(missions.out);
  REQUIRE(j["missions"].size() == 3);
  std::map<std::string, nlohmann::json> by_name;
  for (const auto& m : j["missions"]) {
    by_name[m["name"].get<std::string>()] = m;
    CHECK(m["state"] == "closed");
    // 60 s of control at 50 Hz plus state at 20 Hz: nothing lost on loopback.
    CHECK(m["samples"].get<long long>() >= 60 * 70 - 10);
  }
  // The trial was written by simulate --mission, which stores how each axis was commanded; a
  // UDP recording carries no such record.
  REQUIRE(by_name.count("sysid") == 1);
  const auto& sysid_axes = by_name["sysid"]["axis_control"];
  REQUIRE(sysid_axes.size() == 3);
  for (const auto& a : sysid_axes) CHECK(a["mode"] == "open_loop");
  for (const char* plan : {"transit", "approach"}) {
    INFO(plan);
    REQUIRE(by_name.count(plan) == 1);
    CHECK(by_name[plan]["axis_control"].empty());
  }
  for (const char* plan : {"sysid", "transit", "approach"}) {
    auto sync = nlohmann::json::parse(
        anemone::test::read_file(out / "logs" / (std::string("sync_") + plan + ".out")));
    CHECK(sync["samples"].get<long long>() > 0);
    CHECK(std::filesystem::file_size(out / (std::string(plan) + "_dataset.csv")) > 1000);
  }
  // A model was trained on sysid and evaluated on each test mission beside the baselines.
  CHECK(anemone::test::read_file(out / "logs" / "model_show.out")
            .find("trained on mission(s) sysid ") != std::string::npos);
  for (const char* test : {"approach", "transit"}) {
    INFO(test);
    auto eval = nlohmann::json::parse(
        anemone::test::read_file(out / "logs" / (std::string("eval_h5_") + test + ".out")));
    CHECK(eval["horizon_s"] == 5.0);
    CHECK(eval["outputs"]["depth"]["rmse"].get<double>() > 0);
    CHECK(eval["baselines"]["arx"]["heading"]["rmse"].get<double>() > 0);
    CHECK(std::filesystem::file_size(out / (std::string("predictions_hinf_") + test + ".csv")) >
          1000);
  }
  // Then the small sweep on the same missions: every trial done, none failed.
  auto sweep = nlohmann::json::parse(anemone::test::read_file(out / "logs" / "sweep_run.out"));
  CHECK(sweep["done"] == 12);
  CHECK(sweep["failed"] == 0);
  CHECK(std::filesystem::file_size(out / "sweep_trials.csv") > 1000);
  CHECK(r.out.find("summary:") != std::string::npos);
  for (const char* report : {"report_model", "report_sweep"}) {
    CHECK(std::filesystem::file_size(out / report / "report.html") > 1000);
    CHECK(std::filesystem::file_size(out / report / "report.pdf") > 1000);
  }
}

TEST_CASE(
    "the demo's summary says, once per test mission, that the autopilot held its heading, and "
    "where it read that",
    "[cli][demo][slow]") {
  const auto& out = demo_run().out;
  const auto& r = demo_run().result;
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  // The missions recorded over UDP have no axis_control: the line names the simulator's record
  // of the plan it streamed (simulate --json), which says the autopilot flew heading.
  for (const char* test : {"approach", "transit"}) {
    INFO(test);
    const auto sim = nlohmann::json::parse(
        anemone::test::read_file(out / "logs" / (std::string("simulate_") + test + ".out")));
    bool autopilot = false;
    for (const auto& a : sim["axis_control"])
      autopilot = autopilot || (a["axis"] == "heading" && a["mode"] == "autopilot");
    CHECK(autopilot);
    const std::string line =
        std::string("  ") + test +
        ": heading held by the autopilot (heading PD, the simulator's axis_control of the plan it "
        "sent: a UDP recording has none), so hold is the honest bar there: an input-output "
        "model predicts the turns the thrust would cause, which the autopilot cancels\n";
    const auto at = r.out.find(line);
    CHECK(at != std::string::npos);
    CHECK(r.out.find(line, at + 1) == std::string::npos);  // once
    // Right after that mission's 5 s lines, before the free run.
    CHECK(at < r.out.find("free run"));
  }
  // The training mission is not a test mission: no line for it, though it is in the database.
  CHECK(r.out.find("sysid: heading") == std::string::npos);
}

namespace {

// The processes whose command line holds `needle` (from /proc).
int processes_with(const std::string& needle) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    std::ifstream in(entry.path() / "cmdline", std::ios::binary);
    std::string cmdline((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.find(needle) != std::string::npos) ++n;
  }
  return n;
}

}  // namespace

TEST_CASE("a demo killed while it records leaves no recorder running", "[cli][demo]") {
  // Before, a SIGKILL or SIGTERM to demo left its recorder child running (for ever with SIGPIPE
  // ignored), holding the mission 'recording'.
  anemone::test::TempDir dir;
  const auto out = dir / "d";
  const std::string needle = (out / "anemone.db").string() + " record";
  const pid_t demo = ::fork();
  if (demo == 0) {
    ::signal(SIGPIPE, SIG_IGN);  // inherited through exec, as under systemd
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    const std::string bin = anemone::test::anemone_binary().string();
    const std::string samples = (anemone::test::source_dir() / "sample_missions").string();
    ::execl(bin.c_str(), bin.c_str(), "demo", "--out", out.c_str(), "--quick", "--samples",
            samples.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  bool recording = false;
  for (int i = 0; i < 600 && !recording; ++i) {
    recording = processes_with(needle) > 0;
    if (!recording) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  REQUIRE(recording);
  ::kill(demo, SIGKILL);
  ::waitpid(demo, nullptr, 0);
  int left = 1;
  for (int i = 0; i < 250 && left > 0; ++i) {  // up to 5 s for the recorder to close
    left = processes_with(needle);
    if (left > 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  CHECK(left == 0);
}
