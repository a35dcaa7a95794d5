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

TEST_CASE("the demo records both sample missions live and synchronizes them", "[cli][demo][slow]") {
  anemone::test::TempDir dir;
  auto out = dir / "demo";
  // Run from a folder outside the checkout: the sample missions are found beside the binary.
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir.path());
  auto r = run_anemone({"demo", "--out", out.string(), "--quick"});
  std::filesystem::current_path(cwd);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto missions = run_anemone({"--db", (out / "anemone.db").string(), "missions", "--json"});
  REQUIRE(missions.exit_code == 0);
  auto j = nlohmann::json::parse(missions.out);
  REQUIRE(j["missions"].size() == 2);
  for (const auto& m : j["missions"]) {
    CHECK(m["state"] == "closed");
    // 60 s of control at 50 Hz plus state at 20 Hz: nothing lost on loopback.
    CHECK(m["samples"].get<long long>() >= 60 * 70 - 10);
  }
  for (const char* plan : {"transit", "approach"}) {
    auto sync = nlohmann::json::parse(
        anemone::test::read_file(out / "logs" / (std::string("sync_") + plan + ".out")));
    CHECK(sync["samples"].get<long long>() > 0);
    CHECK(std::filesystem::file_size(out / (std::string(plan) + "_dataset.csv")) > 1000);
  }
  // A model was trained on the transit and evaluated on the approach beside the baselines.
  auto eval = nlohmann::json::parse(anemone::test::read_file(out / "logs" / "eval_h5.out"));
  CHECK(eval["horizon_s"] == 5.0);
  CHECK(eval["outputs"]["depth"]["rmse"].get<double>() > 0);
  CHECK(eval["baselines"]["arx"]["heading"]["rmse"].get<double>() > 0);
  CHECK(std::filesystem::file_size(out / "predictions_hinf.csv") > 1000);
  // Then the small sweep on the recorded missions: every trial done, none failed.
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
