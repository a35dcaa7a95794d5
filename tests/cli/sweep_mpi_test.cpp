// Sweeps under Open MPI through the real binary and real mpirun processes on loopback TCP: the
// same trial metrics as one worker thread (failed trials included), one JSON document on stdout,
// a rank of another kernel build refused, and a killed rank ending the job with the rerun
// resuming from the database.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "support.hpp"

using anemone::test::run_anemone;
using anemone::test::run_program;
using namespace std::chrono_literals;

namespace {

// A small spec on the committed sample missions: 3 hidden sizes x 2 learning rates x 2 seeds =
// 12 trials, of which the 6 with lr = 1e300 diverge (no clipping) and end failed.
std::string mpi_spec(int epochs) {
  const std::string missions = (anemone::test::source_dir() / "sample_missions").string();
  return R"(name = "mpi"
[data]
missions = ["transit", "approach"]
rate = 10
[[data.import]]
mission = "transit"
mapping = ")" +
         missions + R"(/mappings/sample_rov.toml"
dir = ")" +
         missions + R"(/transit"
[[data.import]]
mission = "approach"
mapping = ")" +
         missions + R"(/mappings/sample_rov.toml"
dir = ")" +
         missions + R"(/approach"
[train]
horizon = 5
window = 200
batch-windows = 4
patience = 0
clip = 0
epochs = )" +
         std::to_string(epochs) + R"(
[grid]
hidden = ["2", "4", "8"]
lr = [0.005, 1e300]
[cv]
scheme = "train_test"
train = ["transit"]
test = ["approach"]
seeds = [1, 2]
[eval]
horizons = [2, 5]
)";
}

// mpirun with N ranks on this machine over loopback TCP, allowed to run as root (containers).
std::vector<std::string> mpirun(int ranks) {
  ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
  ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
  return {"mpirun", "--oversubscribe",    "-n",    std::to_string(ranks), "--mca",
          "btl",    "self,tcp",           "--mca", "btl_tcp_if_include",  "lo",
          "--mca",  "oob_tcp_if_include", "lo"};
}

std::vector<std::string> plus(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

nlohmann::json results(const std::filesystem::path& db) {
  auto r = run_anemone({"--db", db.string(), "sweep", "results", "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  return nlohmann::json::parse(r.out);
}

// key -> metrics of every done trial; failed trials map to their reason.
std::map<std::string, nlohmann::json> metrics_by_key(const nlohmann::json& results) {
  std::map<std::string, nlohmann::json> out;
  for (const auto& t : results["trials"]) {
    out[t["key"]] = t["state"] == "done" ? t["metrics"] : nlohmann::json(t.value("reason", ""));
  }
  return out;
}

// The PID of the process whose command line mentions `marker` and whose environment says it is
// MPI rank `rank`; 0 when there is none (yet).
pid_t rank_pid(const std::string& marker, int rank) {
  const std::string wanted = "OMPI_COMM_WORLD_RANK=" + std::to_string(rank);
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const std::string name = entry.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream cmdline(entry.path() / "cmdline", std::ios::binary);
    std::stringstream c;
    c << cmdline.rdbuf();
    if (c.str().find(marker) == std::string::npos || c.str().rfind("mpirun", 0) == 0) continue;
    std::ifstream environ(entry.path() / "environ", std::ios::binary);
    std::string var;
    while (std::getline(environ, var, '\0')) {
      if (var == wanted) return static_cast<pid_t>(std::stoi(name));
    }
  }
  return 0;
}

}  // namespace

TEST_CASE(
    "mpirun -n 3 gives exactly the trial metrics of one worker thread, failed trials included, "
    "and prints one JSON document",
    "[cli][sweep][mpi][slow]") {
  anemone::test::TempDir dir;
  const auto spec = dir / "mpi.toml";
  anemone::test::write_file(spec, mpi_spec(300));
  const auto reference_db = dir / "reference.db";
  auto ref = run_anemone(
      {"--db", reference_db.string(), "sweep", "run", spec.string(), "--workers", "1", "--json"});
  INFO(ref.err);
  REQUIRE(ref.exit_code == 0);
  const auto reference = metrics_by_key(results(reference_db));
  REQUIRE(reference.size() == 12);

  const auto db = dir / "mpi.db";
  const auto command =
      plus(mpirun(3), {anemone::test::anemone_binary().string(), "--db", db.string(), "sweep",
                       "run", spec.string(), "--mpi", "--json"});
  auto r = run_program(command);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  // One document: the workers print nothing (parse() refuses anything after the document).
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["done"] == 6);
  CHECK(j["failed"] == 6);
  CHECK(j["pending"] == 0);
  CHECK(j["mpi"]["ranks"] == 3);
  CHECK(j["mpi"]["trials"] == 12);
  CHECK(j["mpi"]["trials_rank0"].get<int>() < 12);  // the workers trained some
  // An assignment and a report per trial a worker trained (rank 0's own trials need none, and
  // how many it trains depends on timing).
  const int worker_trials = j["mpi"]["trials"].get<int>() - j["mpi"]["trials_rank0"].get<int>();
  CHECK(j["mpi"]["messages_sent"].get<int>() + j["mpi"]["messages_received"].get<int>() >=
        2 * worker_trials);
  CHECK(j["mpi"]["messages_per_trial"].get<double>() > 0.0);
  CHECK(j["mpi"]["bytes_per_trial"].get<double>() > 0.0);
  const auto after = results(db);
  CHECK(metrics_by_key(after) == reference);
  for (const auto& t : after["trials"]) {
    if (t["configuration"]["lr"] == "1e+300") {
      CHECK(t["state"] == "failed");
      CHECK(t["reason"].get<std::string>().find("non-finite") != std::string::npos);
    }
  }

  // Running the finished sweep again under mpirun trains nothing.
  auto again = run_program(command);
  INFO(again.err);
  REQUIRE(again.exit_code == 0);
  const auto j2 = nlohmann::json::parse(again.out);
  CHECK(j2["done"] == 6);
  CHECK(j2["mpi"]["trials"] == 0);
  CHECK(metrics_by_key(results(db)) == reference);
}

TEST_CASE("a killed MPI rank ends the job and the rerun resumes to the uninterrupted results",
          "[cli][sweep][mpi][slow]") {
  anemone::test::TempDir dir;
  const auto spec = dir / "mpi.toml";
  anemone::test::write_file(spec, mpi_spec(3000));
  const auto reference_db = dir / "reference.db";
  auto ref = run_anemone(
      {"--db", reference_db.string(), "sweep", "run", spec.string(), "--workers", "2", "--json"});
  INFO(ref.err);
  REQUIRE(ref.exit_code == 0);
  const auto reference = metrics_by_key(results(reference_db));

  const auto db = dir / "killed.db";
  const auto command =
      plus(mpirun(3), {anemone::test::anemone_binary().string(), "--db", db.string(), "--quiet",
                       "sweep", "run", spec.string(), "--mpi", "--checkpoint-every", "0.2"});
  const auto err_path = dir / "mpirun.err";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::vector<std::string> storage = command;
    std::vector<char*> argv;
    for (auto& a : storage) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::freopen(err_path.c_str(), "w", stderr);
    std::freopen("/dev/null", "w", stdout);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  // Kill rank 1 once a trial is done and rank 1 is (very likely) inside another one.
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  long long done = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(200ms);
    auto st = run_anemone({"--db", db.string(), "sweep", "status", "--json"});
    if (st.exit_code != 0) continue;
    done = nlohmann::json::parse(st.out)["done"].get<long long>();
    if (done >= 1) break;
  }
  REQUIRE(done >= 1);
  std::this_thread::sleep_for(300ms);  // past a checkpoint of the running trials
  const pid_t victim = rank_pid(db.string(), 1);
  REQUIRE(victim > 0);
  REQUIRE(::kill(victim, SIGKILL) == 0);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  const std::string err = anemone::test::read_file(err_path);
  INFO(err);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) != 0);  // mpirun ends the job and says so
  CHECK(err.find("signal 9") != std::string::npos);

  const auto partial = results(db);
  std::size_t finished = 0;
  for (const auto& t : partial["trials"]) finished += t["state"] == "done";
  CHECK(finished < 6);

  // The rerun (here with 2 ranks) takes over the dead job's trials at once and resumes them.
  auto resumed =
      run_program(plus(mpirun(2), {anemone::test::anemone_binary().string(), "--db", db.string(),
                                   "sweep", "run", spec.string(), "--mpi", "--json"}));
  INFO(resumed.err);
  REQUIRE(resumed.exit_code == 0);
  CHECK(nlohmann::json::parse(resumed.out)["done"] == 6);
  const auto after = results(db);
  REQUIRE(after["trials"].size() == 12);
  CHECK(metrics_by_key(after) == reference);
}

TEST_CASE(
    "SIGTERM to every rank stops the MPI sweep with no trial left running (the queued ones go "
    "back too), and the rerun finishes it to the uninterrupted results",
    "[cli][sweep][mpi][slow]") {
  anemone::test::TempDir dir;
  const auto spec = dir / "mpi.toml";
  anemone::test::write_file(spec, mpi_spec(1000));
  const auto reference_db = dir / "reference.db";
  auto ref = run_anemone(
      {"--db", reference_db.string(), "sweep", "run", spec.string(), "--workers", "1", "--json"});
  INFO(ref.err);
  REQUIRE(ref.exit_code == 0);
  const auto reference = metrics_by_key(results(reference_db));

  const auto db = dir / "stopped.db";
  const auto command = plus(mpirun(3), {anemone::test::anemone_binary().string(), "--db",
                                        db.string(), "sweep", "run", spec.string(), "--mpi"});
  const auto err_path = dir / "mpirun.err";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::vector<std::string> storage = command;
    std::vector<char*> argv;
    for (auto& a : storage) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::freopen(err_path.c_str(), "w", stderr);
    std::freopen("/dev/null", "w", stdout);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  // Once every rank holds a trial (a worker holds two: the running one and the next), each rank
  // gets SIGTERM, as srun delivers a job's time limit.
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  long long running = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(100ms);
    auto st = run_anemone({"--db", db.string(), "sweep", "status", "--json"});
    if (st.exit_code != 0) continue;
    running = nlohmann::json::parse(st.out)["running"].get<long long>();
    if (running >= 3) break;
  }
  REQUIRE(running >= 3);
  std::this_thread::sleep_for(300ms);
  for (int rank = 0; rank < 3; ++rank) {
    const pid_t p = rank_pid(db.string(), rank);
    REQUIRE(p > 0);
    REQUIRE(::kill(p, SIGTERM) == 0);
  }
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  const std::string err = anemone::test::read_file(err_path);
  INFO(err);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) != 0);
  CHECK(err.find("stopped by signal SIGTERM") != std::string::npos);

  auto st = run_anemone({"--db", db.string(), "sweep", "status", "--json"});
  REQUIRE(st.exit_code == 0);
  const auto stopped = nlohmann::json::parse(st.out);
  CHECK(stopped["running"] == 0);  // nothing held by the ended job
  CHECK(stopped["pending"].get<int>() > 0);

  auto resumed =
      run_program(plus(mpirun(2), {anemone::test::anemone_binary().string(), "--db", db.string(),
                                   "sweep", "run", spec.string(), "--mpi", "--json"}));
  INFO(resumed.err);
  REQUIRE(resumed.exit_code == 0);
  CHECK(nlohmann::json::parse(resumed.out)["done"] == 6);
  CHECK(metrics_by_key(results(db)) == reference);
}

TEST_CASE("a rank running another kernel build is refused at start, naming both builds",
          "[cli][sweep][mpi]") {
  anemone::test::TempDir dir;
  const auto spec = dir / "mpi.toml";
  anemone::test::write_file(spec, mpi_spec(5));
  // Which build this CPU runs by default: the refusal needs two different ones, which only a
  // CPU with AVX-512 has (ANEMONE_SIMD=generic forces the portable build on one rank).
  auto probe = run_anemone({"--db", (dir / "probe.db").string(), "sweep", "run", spec.string(),
                            "--workers", "2", "--json"});
  REQUIRE(probe.exit_code == 0);
  const std::string build = results(dir / "probe.db")["trials"][0]["kernels"];
  if (build != "avx512") {
    SUCCEED("this CPU runs the generic build only: two builds cannot be mixed here");
    return;
  }
  const auto db = dir / "mixed.db";
  const std::string binary = anemone::test::anemone_binary().string();
  auto r =
      run_program(plus(mpirun(1), {binary, "--db", db.string(), "sweep", "run", spec.string(),
                                   "--mpi", ":", "-n", "1", "env", "ANEMONE_SIMD=generic", binary,
                                   "--db", db.string(), "sweep", "run", spec.string(), "--mpi"}));
  INFO(r.err);
  CHECK(r.exit_code != 0);
  CHECK(r.err.find("rank 1") != std::string::npos);
  CHECK(r.err.find("generic") != std::string::npos);
  CHECK(r.err.find("avx512") != std::string::npos);
  CHECK(!std::filesystem::exists(db));  // refused before rank 0 opened the database
}
