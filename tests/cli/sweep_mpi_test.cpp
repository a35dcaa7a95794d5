// Sweeps under Open MPI through the real binary and real mpirun processes on loopback TCP: the
// same trial metrics as one worker thread (failed trials included), one JSON document on stdout,
// a rank of another kernel build refused, a killed rank ending the job with the rerun resuming
// from the database, and the soak loop of random ranks SIGKILLed at random moments.
#include <fcntl.h>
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
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "anemone/schema/database.hpp"
#include "support.hpp"
#include "sweep_support.hpp"

using anemone::test::metrics_by_key;
using anemone::test::run_anemone;
using anemone::test::run_program;
using anemone::test::sweep_results;
using anemone::test::trial_outcome;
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

// Every rank's PID of the job whose command line mentions `marker` (rank -> PID).
std::map<int, pid_t> rank_pids(const std::string& marker, int ranks) {
  std::map<int, pid_t> out;
  for (int r = 0; r < ranks; ++r) {
    if (const pid_t pid = rank_pid(marker, r)) out[r] = pid;
  }
  return out;
}

// Starts `argv` (looked up on PATH) in its own process group with stdout to /dev/null and stderr
// to `err`; returns its PID.
pid_t spawn(const std::vector<std::string>& argv, const std::filesystem::path& err) {
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::setpgid(0, 0);
    std::vector<std::string> storage = argv;
    std::vector<char*> args;
    for (auto& a : storage) args.push_back(a.data());
    args.push_back(nullptr);
    // dup2, not freopen: freopen would flush the parent's unwritten stdout buffer a second time.
    const int err_fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int null_fd = ::open("/dev/null", O_WRONLY);
    if (err_fd < 0 || null_fd < 0 || ::dup2(err_fd, 2) < 0 || ::dup2(null_fd, 1) < 0) ::_exit(126);
    ::execvp(args[0], args.data());
    ::_exit(127);
  }
  return pid;
}

// "137" or "1 or 137": the exit codes seen.
std::string codes_text(const std::set<int>& codes) {
  std::string out;
  for (int c : codes) out += (out.empty() ? "" : " or ") + std::to_string(c);
  return out.empty() ? "-" : out;
}

// Waits up to `limit` for `pid`; on time out prints what of its process group still runs (each
// process's state and kernel wait channel: which of mpirun and the ranks hung, and where), kills
// the group and returns false.
bool wait_for(pid_t pid, int& status, std::chrono::seconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) return true;
    std::this_thread::sleep_for(20ms);
  }
  const auto ps = run_program({"ps", "-o", "pid,ppid,stat,etime,time,wchan:24,args", "-g",
                               std::to_string(pid), "--width", "250"});
  WARN("job " << pid << " still running after " << limit.count() << " s:\n" << ps.out);
  ::kill(-pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return false;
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
  const auto reference = metrics_by_key(sweep_results(reference_db));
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
  const auto after = sweep_results(db);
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
  CHECK(metrics_by_key(sweep_results(db)) == reference);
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
  const auto reference = metrics_by_key(sweep_results(reference_db));

  const auto db = dir / "killed.db";
  const auto command =
      plus(mpirun(3), {anemone::test::anemone_binary().string(), "--db", db.string(), "--quiet",
                       "sweep", "run", spec.string(), "--mpi", "--checkpoint-every", "0.2"});
  const auto err_path = dir / "mpirun.err";
  const pid_t pid = spawn(command, err_path);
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

  const auto partial = sweep_results(db);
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
  const auto after = sweep_results(db);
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
  const auto reference = metrics_by_key(sweep_results(reference_db));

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
  CHECK(metrics_by_key(sweep_results(db)) == reference);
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
  const std::string build = sweep_results(dir / "probe.db")["trials"][0]["kernels"];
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

// The soak loop (docs/RELIABILITY.md, "Sweeps"): a small sweep under `mpirun -n 2` or `-n 3`,
// a random rank (rank 0 or a worker) SIGKILLed at a random moment, the job rerun after each
// kill, then run to its end. After each kill: mpirun exited non-zero saying the job was aborted
// (and, unless the kill came while the job started, naming the dead rank) and left no rank
// running, the database is whole, no trial lost or duplicated, every ended trial equal to the
// uninterrupted run's, every trial still running counted abandoned by sweep status. Every run has
// --lease 3600, so a trial a killed job held can only be taken over through its dead process (rank
// 0's PID holds every lease): if that failed, the final run would leave it running and the sweep
// unfinished. CI runs 3 kills; scripts/soak.sh sets ANEMONE_SOAK_MPI_KILLS.
TEST_CASE("random SIGKILLs of MPI ranks never lose or duplicate a trial and change no result",
          "[cli][sweep][mpi][soak][slow]") {
  const int kills = anemone::test::env_count("ANEMONE_SOAK_MPI_KILLS", 3);
  const auto seed = static_cast<std::uint32_t>(
      anemone::test::env_count("ANEMONE_SOAK_SEED", static_cast<int>(std::random_device{}() >> 1)));
  std::mt19937 rng(seed);
  INFO("ANEMONE_SOAK_SEED=" << seed);
  anemone::test::TempDir dir;
  // 12 trials: 6 train 600 epochs, the 6 with lr 1e300 fail at once (failed trials must not be
  // lost or run twice either).
  const auto spec = dir / "soak.toml";
  anemone::test::write_file(spec, mpi_spec(600));
  const auto reference_db = dir / "reference.db";
  auto ref = run_anemone(
      {"--db", reference_db.string(), "sweep", "run", spec.string(), "--workers", "2", "--json"});
  INFO(ref.err);
  REQUIRE(ref.exit_code == 0);
  const auto reference = metrics_by_key(sweep_results(reference_db));
  REQUIRE(reference.size() == 12);

  auto command = [&](const std::filesystem::path& db, int ranks) {
    return plus(mpirun(ranks),
                {anemone::test::anemone_binary().string(), "--db", db.string(), "--quiet", "sweep",
                 "run", spec.string(), "--mpi", "--checkpoint-every", "0.2", "--lease", "3600"});
  };
  int databases = 1;
  auto db = dir / "killed-1.db";
  int landed = 0;            // kills of a live rank
  int rank0 = 0;             // of which rank 0
  int finished = 0;          // jobs that ended before their kill
  int stale = 0;             // trials left running by a killed job (taken over by the next run)
  double teardown = 0;       // the longest time from the kill to mpirun's exit
  std::set<int> exit_codes;  // mpirun's after a kill
  int named_reports = 0;     // mpirun's report named the killed rank and signal 9
  for (int k = 0; k < kills; ++k) {
    const int ranks = std::uniform_int_distribution<int>(2, 3)(rng);
    const int victim = std::uniform_int_distribution<int>(0, ranks - 1)(rng);
    const int delay_ms = std::uniform_int_distribution<int>(200, 3000)(rng);
    INFO("kill " << k << ": rank " << victim << " of " << ranks << " after " << delay_ms
                 << " ms on " << db.filename());
    const auto err_path = dir / ("mpirun-" + std::to_string(k) + ".err");
    const pid_t job = spawn(command(db, ranks), err_path);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    // The victim, once it exists (a kill that comes before the rank has started waits for it).
    pid_t pid = 0;
    int status = 0;
    bool ended = false;
    while (!(pid = rank_pid(db.string(), victim))) {
      if (::waitpid(job, &status, WNOHANG) == job) {
        ended = true;
        break;
      }
      std::this_thread::sleep_for(10ms);
    }
    const auto killed_at = std::chrono::steady_clock::now();
    if (!ended) ::kill(pid, SIGKILL);
    if (!ended && !wait_for(job, status, 60s)) {  // a dead rank ends the whole job
      FAIL("mpirun did not end within 60 s of the kill; its stderr:\n"
           << anemone::test::read_file(err_path));
    }
    const std::string err = anemone::test::read_file(err_path);
    INFO(err);
    REQUIRE(WIFEXITED(status));
    if (WEXITSTATUS(status) == 0) {
      ++finished;  // the sweep ended before the kill
    } else {
      ++landed;
      rank0 += victim == 0;
      exit_codes.insert(WEXITSTATUS(status));
      teardown = std::max(
          teardown,
          std::chrono::duration<double>(std::chrono::steady_clock::now() - killed_at).count());
      // mpirun says the job was aborted, and mostly which rank died and how (a rank killed while
      // the job starts can leave only the first line: Open MPI's report, not anemone's).
      const bool named = err.find("mpirun noticed that process rank " + std::to_string(victim)) !=
                             std::string::npos &&
                         err.find("signal 9") != std::string::npos;
      CHECK((named || err.find("the job has been aborted") != std::string::npos));
      named_reports += named;
    }
    // No rank of the job outlives mpirun (a survivor would hold leases and write the database).
    CHECK(rank_pids(db.string(), 3).empty());

    auto st = run_anemone({"--db", db.string(), "sweep", "status", "--json"});
    if (st.exit_code != 0) continue;  // killed before the sweep was stored
    {
      auto database = anemone::schema::Database::open(db);
      REQUIRE(database.integrity_problems().empty());
    }
    // Every trial the dead job held is seen as abandoned: its lease's process (rank 0) is gone.
    const auto status_json = nlohmann::json::parse(st.out);
    CHECK(status_json["abandoned"] == status_json["running"]);
    stale += status_json["abandoned"].get<int>();
    const auto partial = sweep_results(db);
    REQUIRE(partial["trials"].size() == 12);
    std::set<std::string> keys;
    for (const auto& t : partial["trials"]) {
      keys.insert(t["key"].get<std::string>());
      if (t["state"] == "done" || t["state"] == "failed") {
        CHECK(trial_outcome(t) == reference.at(t["key"]));
      }
    }
    CHECK(keys.size() == 12);
    if (metrics_by_key(partial) == reference) {  // this database's sweep is complete
      db = dir / ("killed-" + std::to_string(++databases) + ".db");
    }
  }
  // The last database run to its end (with 2 ranks), and every trial compared.
  auto resumed = run_program(
      plus(mpirun(2), {anemone::test::anemone_binary().string(), "--db", db.string(), "sweep",
                       "run", spec.string(), "--mpi", "--lease", "3600", "--json"}));
  INFO(resumed.err);
  REQUIRE(resumed.exit_code == 0);
  CHECK(nlohmann::json::parse(resumed.out)["done"] == 6);
  CHECK(nlohmann::json::parse(resumed.out)["failed"] == 6);
  const auto after = sweep_results(db);
  REQUIRE(after["trials"].size() == 12);
  CHECK(metrics_by_key(after) == reference);
  std::printf(
      "soak mpi: %d SIGKILLs of MPI ranks (%d of a live rank, %d of them rank 0; %d job(s) had "
      "finished) over %d sweeps, seed %u: %d trials left running by killed jobs taken over at "
      "once, mpirun exited with %s within %.1f s of each kill (its report named the killed "
      "rank and signal 9 %d times), 12 of 12 trials once each, results equal to the "
      "uninterrupted run\n",
      kills, landed, rank0, finished, databases, seed, stale, codes_text(exit_codes).c_str(),
      teardown, named_reports);
  std::fflush(stdout);
}
