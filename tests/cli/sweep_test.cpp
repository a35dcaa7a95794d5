// Sweeps end to end through the real binary and a real database: sample_missions/sweeps/
// small.toml on an empty database, SIGKILL and resume, 1 worker against 2, a trial's train
// command run by hand, a failing configuration, export-model.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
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
using anemone::test::sweep_results;
using namespace std::chrono_literals;

namespace {

std::filesystem::path small_spec() {
  return anemone::test::source_dir() / "sample_missions/sweeps/small.toml";
}

// Replaces every occurrence of `from` in `text` (at least one) by `to`.
void replace_all(std::string& text, const std::string& from, const std::string& to) {
  REQUIRE(text.find(from) != std::string::npos);
  for (auto at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
}

// small.toml as `name` in `dir`, its relative paths made absolute, with `epochs` epochs per trial
// instead of its 3000: these tests check the sweep machinery, not the science, and a full trial
// on the 400 s sysid trial costs about 2.4 times one on the transit, so the spec as shipped
// would add minutes to CI.
std::filesystem::path small_copy(
    const std::filesystem::path& dir, const std::string& name, const std::string& epochs,
    const std::vector<std::pair<std::string, std::string>>& more = {}) {
  std::string text = anemone::test::read_file(small_spec());
  replace_all(text, "epochs = 3000", "epochs = " + epochs);
  for (const auto& [from, to] : more) replace_all(text, from, to);
  const auto samples = anemone::test::source_dir() / "sample_missions";
  replace_all(text, "../mappings/", (samples / "mappings").string() + "/");
  for (const std::string m : {"sysid", "transit", "approach"})
    replace_all(text, "\"../" + m + "\"", "\"" + (samples / m).string() + "\"");
  const auto spec = dir / name;
  anemone::test::write_file(spec, text);
  return spec;
}

// The [[data.import]] entries of the committed sample missions, for a spec's [data] table.
std::string sample_imports() {
  const std::string missions = (anemone::test::source_dir() / "sample_missions").string();
  std::string out;
  for (const std::string m : {"transit", "approach"}) {
    out += "[[data.import]]\nmission = \"" + m + "\"\nmapping = \"" + missions +
           "/mappings/sample_rov.toml\"\ndir = \"" + missions + "/" + m + "\"\n";
  }
  return out;
}

// Splits a command line written by train_command (no quoting needed for the sample missions).
std::vector<std::string> words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// The records of an RFC 4180 file (quoted fields may hold commas; CRLF line ends).
std::vector<std::vector<std::string>> csv_records(const std::string& text) {
  std::vector<std::vector<std::string>> records(1, std::vector<std::string>(1));
  bool quoted = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted && c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
      records.back().back() += '"';
      ++i;
    } else if (c == '"') {
      quoted = !quoted;
    } else if (!quoted && c == ',') {
      records.back().emplace_back();
    } else if (!quoted && c == '\r') {
      continue;
    } else if (!quoted && c == '\n') {
      records.emplace_back(1);
    } else {
      records.back().back() += c;
    }
  }
  if (records.back().size() == 1 && records.back()[0].empty()) records.pop_back();
  return records;
}

}  // namespace

TEST_CASE("small.toml runs on an empty database and a second run does nothing",
          "[cli][sweep][slow]") {
  anemone::test::TempDir dir;
  const auto db = dir / "a.db";
  const auto spec = small_copy(dir.path(), "small.toml", "1000");
  auto r =
      run_anemone({"--db", db.string(), "sweep", "run", spec.string(), "--workers", "2", "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto summary = nlohmann::json::parse(r.out);
  CHECK(summary["done"] == 12);
  CHECK(summary["failed"] == 0);
  REQUIRE(summary["sweep_id"].is_string());

  const auto j = sweep_results(db);
  REQUIRE(j["trials"].size() == 12);
  for (const auto& t : j["trials"]) {
    CHECK(t["state"] == "done");
    CHECK(t["kernels"].is_string());
    CHECK(t["parameters"].get<int>() > 0);
    CHECK(t["epochs_run"] == 1000);
    for (const char* h : {"2", "5"}) {
      for (const char* out : {"depth", "heading"}) {
        for (const char* m : {"rmse", "fit_pct", "nrmse", "max_abs"}) {
          CHECK(t["metrics"][h][out][m].is_number());
        }
      }
    }
    CHECK(t["train_command"].get<std::string>().rfind("anemone train --mission sysid", 0) == 0);
  }
  REQUIRE(j["baselines"].size() == 1);
  CHECK(j["baselines"][0]["baselines"]["hold"]["5"]["depth"]["rmse"].is_number());

  // Running the finished sweep again trains nothing and prints the same summary.
  auto again = run_anemone({"--db", db.string(), "sweep", "run", spec.string(), "--json"});
  INFO(again.err);
  REQUIRE(again.exit_code == 0);
  CHECK(nlohmann::json::parse(again.out) == summary);
  CHECK(metrics_by_key(sweep_results(db)) == metrics_by_key(j));

  auto status = run_anemone({"--db", db.string(), "sweep", "status", "--json"});
  REQUIRE(status.exit_code == 0);
  const auto s = nlohmann::json::parse(status.out);
  CHECK(s["done"] == 12);
  CHECK(s["pending"] == 0);
  CHECK(s["state"] == "finished");

  // The comparative report, from the database alone.
  const auto report_dir = dir / "report";
  auto rep = run_anemone(
      {"--db", db.string(), "report", "--out", report_dir.string(), "--format", "html,csv"});
  INFO(rep.err);
  REQUIRE(rep.exit_code == 0);
  const std::string html = anemone::test::read_file(report_dir / "report.html");
  CHECK(html.find("hidden=16 P=2") != std::string::npos);
  CHECK(html.find(summary["sweep_id"].get<std::string>()) != std::string::npos);
  CHECK(std::filesystem::is_directory(report_dir / "csv"));
  // The seed ensemble beside the per-seed mean: the architecture table's value is what eval of
  // the two stored models as an ensemble measures on the test missions pooled (nrmse at 5 s, the
  // mean over the outputs).
  {
    std::vector<std::string> eval = {"--db",      db.string(), "eval",      "--mission", "approach",
                                     "--mission", "transit",   "--horizon", "5",         "--json"};
    for (const auto& t : j["trials"]) {
      if (t["configuration"]["hidden"] != "16" || t["configuration"]["P"] != "2") continue;
      const auto file = dir / ("seed" + std::to_string(t["seed"].get<int>()) + ".model");
      REQUIRE(run_anemone({"--db", db.string(), "sweep", "export-model", "--trial",
                           t["key"].get<std::string>(), "--out", file.string()})
                  .exit_code == 0);
      eval.insert(eval.end(), {"--model", file.string()});
    }
    REQUIRE(eval.size() == 10 + 4);
    auto ensemble = run_anemone(eval);
    INFO(ensemble.err);
    REQUIRE(ensemble.exit_code == 0);
    const auto e = nlohmann::json::parse(ensemble.out)["outputs"];
    const double expected =
        (e["depth"]["nrmse"].get<double>() + e["heading"]["nrmse"].get<double>()) / 2;
    const auto table = csv_records(anemone::test::read_file(report_dir / "csv/architectures.csv"));
    const auto& header = table.front();
    // One fold: one ensemble per configuration, a plain number (no mean and std columns).
    const auto column = std::find(header.begin(), header.end(), "NRMSE, horizon 5 s Ensemble");
    REQUIRE(column != header.end());
    bool found = false;
    for (const auto& row : table) {
      if (row.front() != "hidden=16 P=2" && row.front() != "hidden=16 P=2 \u2020") continue;
      found = true;
      CHECK(std::stod(row[static_cast<std::size_t>(column - header.begin())]) ==
            Approx(expected).epsilon(1e-12));
    }
    CHECK(found);
  }

  SECTION("a trial's train command, run by hand, gives its model and its metrics") {
    const auto& trial = j["trials"][3];
    auto cmd = words(trial["train_command"].get<std::string>());
    REQUIRE(cmd.front() == "anemone");
    cmd.erase(cmd.begin());
    const auto model = dir / "hand.model";
    cmd.insert(cmd.begin(), {"--db", db.string()});
    cmd.insert(cmd.end(), {"--out", model.string()});
    auto train = run_anemone(cmd);
    INFO(train.err);
    REQUIRE(train.exit_code == 0);

    // The stored model has the same parameters bit for bit.
    const auto exported = dir / "exported.model";
    auto ex =
        run_anemone({"--db", db.string(), "sweep", "export-model", "--trial",
                     trial["key"].get<std::string>().substr(0, 10), "--out", exported.string()});
    INFO(ex.err);
    REQUIRE(ex.exit_code == 0);
    auto show = [&](const std::filesystem::path& m) {
      auto out = run_anemone({"model", "show", m.string(), "--json"});
      REQUIRE(out.exit_code == 0);
      auto js = nlohmann::json::parse(out.out);
      // Wall times, the only things that differ: the training's and the start choice's.
      js["training"].erase("seconds");
      if (js["recipe"].is_object()) js["recipe"].erase("seconds");
      return js;
    };
    CHECK(show(model) == show(exported));

    for (const char* h : {"2", "5"}) {
      auto eval = run_anemone({"--db", db.string(), "eval", "--model", model.string(), "--mission",
                               "approach", "--mission", "transit", "--horizon", h, "--json"});
      INFO(eval.err);
      REQUIRE(eval.exit_code == 0);
      const auto e = nlohmann::json::parse(eval.out);
      for (const char* out : {"depth", "heading"}) {
        for (const char* m : {"rmse", "fit_pct", "nrmse", "max_abs"}) {
          CHECK(e["outputs"][out][m] == trial["metrics"][h][out][m]);
        }
      }
    }
  }
}

TEST_CASE(
    "a sweep killed with SIGKILL resumes to the results of an uninterrupted run, and 1 "
    "worker equals 2",
    "[cli][sweep][slow]") {
  anemone::test::TempDir dir;
  const auto spec = small_copy(dir.path(), "small.toml", "500");
  const auto reference_db = dir / "reference.db";
  auto ref = run_anemone(
      {"--db", reference_db.string(), "sweep", "run", spec.string(), "--workers", "1", "--json"});
  INFO(ref.err);
  REQUIRE(ref.exit_code == 0);
  const auto reference = metrics_by_key(sweep_results(reference_db));
  REQUIRE(reference.size() == 12);

  const auto db = dir / "killed.db";
  // One worker, a checkpoint every 0.2 s: the killed trial resumes from its trainer state.
  std::vector<std::string> args = {anemone::test::anemone_binary().string(),
                                   "--db",
                                   db.string(),
                                   "--quiet",
                                   "sweep",
                                   "run",
                                   spec.string(),
                                   "--workers",
                                   "1",
                                   "--checkpoint-every",
                                   "0.2"};
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  // Kill it once a few trials are done and another is running.
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  long long done = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(300ms);
    auto st = run_anemone({"--db", db.string(), "sweep", "status", "--json"});
    if (st.exit_code != 0) continue;
    done = nlohmann::json::parse(st.out)["done"].get<long long>();
    if (done >= 3) break;
  }
  std::this_thread::sleep_for(500ms);  // into the next trial, past a checkpoint
  REQUIRE(::kill(pid, SIGKILL) == 0);
  REQUIRE(done >= 3);
  // Not reaped yet: the killed sweep stays a zombie until this test waits for it, as a killed
  // MPI job's rank 0 does until init reaps it. Its PID still exists, but its lease is dead.
  auto state = [&] {  // /proc/PID/stat: "PID (COMM) STATE ..."
    const std::string stat = anemone::test::read_file("/proc/" + std::to_string(pid) + "/stat");
    const auto close = stat.rfind(')');
    return close == std::string::npos || close + 2 >= stat.size() ? '?' : stat[close + 2];
  };
  for (int i = 0; i < 500 && state() != 'Z'; ++i) std::this_thread::sleep_for(10ms);
  REQUIRE(state() == 'Z');

  const auto partial = sweep_results(db);
  std::size_t running = 0, finished = 0;
  for (const auto& t : partial["trials"]) {
    running += t["state"] == "running";
    finished += t["state"] == "done";
  }
  CHECK(finished < 12);
  CHECK(running == 1);  // the killed trial, its lease held by a dead process
  // sweep status says so, and what happens next.
  auto status_text = run_anemone({"--db", db.string(), "sweep", "status"});
  CHECK(status_text.out.find("1 running trial(s) held by a process that is gone") !=
        std::string::npos);
  CHECK(nlohmann::json::parse(
            run_anemone({"--db", db.string(), "sweep", "status", "--json"}).out)["abandoned"] == 1);

  // --lease 3600: the killed trial can only be taken over because its process is dead.
  auto resumed = run_anemone({"--db", db.string(), "sweep", "run", spec.string(), "--workers", "2",
                              "--lease", "3600", "--json"});
  INFO(resumed.err);
  REQUIRE(resumed.exit_code == 0);
  CHECK(nlohmann::json::parse(resumed.out)["done"] == 12);
  const auto after = sweep_results(db);
  REQUIRE(after["trials"].size() == 12);  // none lost, none duplicated
  CHECK(metrics_by_key(after) == reference);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  CHECK(WIFSIGNALED(status));
}

// The soak loop (docs/RELIABILITY.md, "Sweeps"): a small sweep SIGKILLed at random moments,
// restarted after each kill, then run to its end; no trial lost or duplicated, and the results
// equal an uninterrupted run's. CI runs 3 kills; scripts/soak.sh sets ANEMONE_SOAK_SWEEP_KILLS.
TEST_CASE("random SIGKILLs of a sweep never lose or duplicate a trial and change no result",
          "[cli][sweep][soak][slow]") {
  const int kills = anemone::test::env_count("ANEMONE_SOAK_SWEEP_KILLS", 3);
  const auto seed = static_cast<std::uint32_t>(
      anemone::test::env_count("ANEMONE_SOAK_SEED", static_cast<int>(std::random_device{}() >> 1)));
  std::mt19937 rng(seed);
  INFO("ANEMONE_SOAK_SEED=" << seed);
  anemone::test::TempDir dir;
  // small.toml cut to 4 trials (2 hidden sizes x 2 IIR orders, one seed), 400 epochs each.
  const auto spec = small_copy(dir.path(), "soak.toml", "400",
                               {{"hidden = [\"4\", \"8\", \"16\"]", "hidden = [\"4\", \"8\"]"},
                                {"seeds = [1, 2]", "seeds = [1]"}});

  const auto reference_db = dir / "reference.db";
  auto ref = run_anemone(
      {"--db", reference_db.string(), "sweep", "run", spec.string(), "--workers", "1", "--json"});
  INFO(ref.err);
  REQUIRE(ref.exit_code == 0);
  const auto reference = metrics_by_key(sweep_results(reference_db));
  REQUIRE(reference.size() == 4);

  // When a sweep is done the loop goes on with a new database, so that every kill hits work.
  int databases = 1;
  auto db = dir / "killed-1.db";
  std::vector<std::string> args = {anemone::test::anemone_binary().string(),
                                   "--db",
                                   db.string(),
                                   "--quiet",
                                   "sweep",
                                   "run",
                                   spec.string(),
                                   "--workers",
                                   "2",
                                   "--checkpoint-every",
                                   "0.2"};
  int landed = 0;    // kills that hit a running sweep
  int finished = 0;  // runs that ended before their kill
  for (int k = 0; k < kills; ++k) {
    INFO("kill " << k << " on " << db.filename());
    args[2] = db.string();
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    std::this_thread::sleep_for(
        std::chrono::milliseconds(std::uniform_int_distribution<int>(50, 1500)(rng)));
    ::kill(pid, SIGKILL);
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    if (WIFSIGNALED(status)) {
      ++landed;
    } else {
      REQUIRE(WIFEXITED(status));
      REQUIRE(WEXITSTATUS(status) == 0);
      ++finished;
    }
    // After every kill: a whole database, and each trial once (none lost, none twice).
    auto st = run_anemone({"--db", db.string(), "sweep", "status", "--json"});
    if (st.exit_code != 0) continue;  // killed before the sweep was stored
    {
      auto database = anemone::schema::Database::open(db);
      REQUIRE(database.integrity_problems().empty());
    }
    const auto partial = sweep_results(db);
    REQUIRE(partial["trials"].size() == 4);
    std::set<std::string> keys;
    for (const auto& t : partial["trials"]) {
      keys.insert(t["key"].get<std::string>());
      if (t["state"] == "done") CHECK(t["metrics"] == reference.at(t["key"]));
    }
    CHECK(keys.size() == 4);
    if (metrics_by_key(partial) == reference) {  // this database's sweep is complete
      db = dir / ("killed-" + std::to_string(++databases) + ".db");
    }
  }
  auto resumed =
      run_anemone({"--db", db.string(), "sweep", "run", spec.string(), "--workers", "2", "--json"});
  INFO(resumed.err);
  REQUIRE(resumed.exit_code == 0);
  CHECK(nlohmann::json::parse(resumed.out)["done"] == 4);
  const auto after = sweep_results(db);
  REQUIRE(after["trials"].size() == 4);
  CHECK(metrics_by_key(after) == reference);
  std::printf(
      "soak sweep: %d SIGKILLs (%d hit a running sweep, %d runs had finished) over %d sweeps, "
      "seed %u: 4 of 4 trials once each, results equal to the uninterrupted run\n",
      kills, landed, finished, databases, seed);
  std::fflush(stdout);
}

namespace {

// `anemone ARGS...` started in the background, its stdout and stderr into `log`.
pid_t spawn_anemone(std::vector<std::string> args, const std::filesystem::path& log) {
  args.insert(args.begin(), anemone::test::anemone_binary().string());
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::FILE* out = std::fopen(log.c_str(), "w");
    if (out) {
      ::dup2(::fileno(out), 1);
      ::dup2(::fileno(out), 2);
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

int exit_code_of(pid_t pid) {
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

}  // namespace

TEST_CASE("two runs of one sweep both return when every trial has ended; a cancelled run fails",
          "[cli][sweep]") {
  anemone::test::TempDir dir;
  const auto db = (dir / "s.db").string();
  // Four trials of about a second each on the sample missions.
  anemone::test::write_file(
      dir / "s.toml",
      "name = \"two\"\n[data]\nmissions = [\"transit\", \"approach\"]\nrate = 10\n" +
          sample_imports() +
          "[train]\nepochs = 3000\n"
          "window = 200\npatience = 0\n[grid]\n"
          "hidden = [\"4\", \"8\"]\nP = [1, 2]\n[cv]\n"
          "scheme = \"train_test\"\ntrain = [\"transit\"]\n"
          "test = [\"approach\"]\n");
  const std::string spec = (dir / "s.toml").string();
  const pid_t first = spawn_anemone({"--db", db, "-q", "sweep", "run", spec}, dir / "a.log");
  std::this_thread::sleep_for(300ms);
  const pid_t second = spawn_anemone({"--db", db, "-q", "sweep", "run", spec}, dir / "b.log");
  // Before, the one that ran out of pending trials first exited 0 while the other still ran one.
  const int a = exit_code_of(first), b = exit_code_of(second);
  INFO(anemone::test::read_file(dir / "a.log") << anemone::test::read_file(dir / "b.log"));
  CHECK(a == 0);
  CHECK(b == 0);
  auto status = nlohmann::json::parse(run_anemone({"--db", db, "sweep", "status", "--json"}).out);
  CHECK(status["done"] == 4);
  CHECK(status["running"] == 0);

  // Cancelled after its first trial: the run ends with trials left, and says so with exit 1.
  const auto db2 = (dir / "c.db").string();
  const pid_t run = spawn_anemone({"--db", db2, "-q", "sweep", "run", spec}, dir / "c.log");
  for (int i = 0; i < 600; ++i) {
    auto st = run_anemone({"--db", db2, "sweep", "status", "--json"});
    if (st.exit_code == 0 && nlohmann::json::parse(st.out)["done"].get<int>() >= 1) break;
    std::this_thread::sleep_for(50ms);
  }
  // Deleting it under the running process is refused (the runner died on "no sweep" before).
  // (One worker claims the next trial within milliseconds of the last: three are left.)
  const std::string id = nlohmann::json::parse(
      run_anemone({"--db", db2, "sweep", "status", "--json"}).out)["sweep_id"];
  auto under = run_anemone({"--db", db2, "sweep", "delete", id, "--yes"});
  CHECK(under.exit_code == 1);
  CHECK_THAT(under.err, Catch::Contains("running in another process"));
  // So is deleting a mission it trains on (the sweep finished as "done" on data that was gone).
  auto mission = run_anemone({"--db", db2, "missions", "delete", "transit", "--yes"});
  CHECK(mission.exit_code == 1);
  CHECK_THAT(mission.err,
             Catch::Contains("is used by sweep " + id) && Catch::Contains("nothing was deleted"));
  REQUIRE(run_anemone({"--db", db2, "sweep", "cancel"}).exit_code == 0);
  CHECK(exit_code_of(run) == 1);
  CHECK_THAT(anemone::test::read_file(dir / "c.log"),
             Catch::Contains("was cancelled (sweep cancel) with") &&
                 Catch::Contains("run the same command again to continue it"));

  // An empty id (an unset shell variable) is refused, not read as the prefix of every id: it
  // deleted the latest sweep, and the mission's newest dataset.
  auto r = run_anemone({"--db", db, "sweep", "delete", "", "--yes"});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Catch::Contains("must not be empty"));
  r = run_anemone({"--db", db, "datasets", "delete", "", "--mission", "transit", "--yes"});
  CHECK(r.exit_code == 2);
  CHECK(run_anemone({"--db", db, "sweep", "status"}).exit_code == 0);
  r = run_anemone({"--db", db, "datasets", "--mission", "transit", "--json"});
  CHECK(nlohmann::json::parse(r.out)["datasets"].size() == 1);
  r = run_anemone({"--db", db, "sweep", "run", spec, "--workers", "0"});
  CHECK(r.exit_code == 2);  // a usage error, before any dataset is synchronized

  // A trial row whose stored JSON is damaged: named, instead of nlohmann's raw parse error.
  {
    auto database = anemone::schema::Database::open(db);
    database.exec("UPDATE trials SET result = '{\"metrics\": ' WHERE rowid = 1");
  }
  for (const char* command : {"status", "results"}) {
    r = run_anemone({"--db", db, "sweep", command});
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::Contains("of sweep ") &&
                          Catch::Contains(": its result is damaged in the database (not JSON)"));
  }
}

TEST_CASE("a configuration that diverges ends failed with its reason and the rest finish",
          "[cli][sweep]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "bad.toml", R"(name = "bad"
[data]
missions = ["transit", "approach"]
rate = 10
)" + sample_imports() + R"([train]
epochs = 20
clip = 0
window = 200
[grid]
lr = [0.005, 1e300]
[cv]
scheme = "train_test"
train = ["transit"]
test = ["approach"]
)");
  const auto db = dir / "a.db";
  auto r =
      run_anemone({"--db", db.string(), "sweep", "run", (dir / "bad.toml").string(), "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto summary = nlohmann::json::parse(r.out);
  CHECK(summary["done"] == 1);
  CHECK(summary["failed"] == 1);
  const auto j = sweep_results(db);
  for (const auto& t : j["trials"]) {
    if (t["configuration"]["lr"] == "1e+300") {
      CHECK(t["state"] == "failed");
      CHECK(!t["reason"].get<std::string>().empty());
    } else {
      CHECK(t["state"] == "done");
    }
  }
  // The failed configuration has no rank and no parameter count (it read "2 ... 0" before).
  r = run_anemone({"--db", db.string(), "sweep", "results"});
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Matches("(.|\n)*\n   1  lr=0\\.005 (.|\n)*") &&
                        Catch::Matches("(.|\n)*\n   -  lr=1e\\+300 +- +- +0 +1 (.|\n)*"));

  // Every trial failed: the report says so and why, not "run it first".
  anemone::test::write_file(dir / "allbad.toml", R"(name = "allbad"
[data]
missions = ["transit", "approach"]
rate = 10
[train]
epochs = 20
clip = 0
window = 200
[grid]
lr = [1e300]
[cv]
scheme = "train_test"
train = ["transit"]
test = ["approach"]
)");
  REQUIRE(run_anemone({"--db", db.string(), "-q", "sweep", "run", (dir / "allbad.toml").string()})
              .exit_code == 0);
  r = run_anemone({"--db", db.string(), "report", "--out", (dir / "rep").string()});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err,
             Catch::Contains("every trial failed (") && Catch::Contains("nothing to report"));
}

TEST_CASE("a trial that gives no architecture chooses its recipe as its train command does",
          "[cli][sweep][recipe]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "auto.toml", R"(name = "auto"
[data]
missions = ["transit", "approach"]
inputs = ["tau_z"]
outputs = ["depth"]
rate = 10
)" + sample_imports() + R"([grid]
anchor-stride = [1]
[cv]
scheme = "train_test"
train = ["transit"]
test = ["approach"]
seeds = [1]
[eval]
horizons = ["inf"]
)");
  const auto db = dir / "a.db";
  anemone::test::run_json(
      {"--db", db.string(), "sweep", "run", (dir / "auto.toml").string(), "--json"});
  const auto trials = sweep_results(db)["trials"];
  REQUIRE(trials.size() == 1);
  REQUIRE(trials[0]["state"] == "done");
  const std::string key = trials[0]["key"];
  const std::string trial_model = (dir / "trial.model").string();
  auto r = run_anemone(
      {"--db", db.string(), "-q", "sweep", "export-model", "--trial", key, "--out", trial_model});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  // The trial's command, as the sweep records it.
  const std::string command_model = (dir / "command.model").string();
  r = run_anemone({"--db", db.string(), "-q", "train", "--mission", "transit", "--inputs", "tau_z",
                   "--outputs", "depth", "--rate", "10", "--anchor-stride", "1", "--seed", "1",
                   "--out", command_model});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto trial = anemone::test::run_json({"model", "show", trial_model, "--json"});
  const auto command = anemone::test::run_json({"model", "show", command_model, "--json"});
  REQUIRE(trial["recipe"].is_object());
  CHECK(trial["recipe"]["selected"] == true);
  CHECK(trial["recipe"]["chosen"] == command["recipe"]["chosen"]);
  CHECK(trial["recipe"]["scores"] == command["recipe"]["scores"]);
  CHECK(trial["layers_spec"] == command["layers_spec"]);
  CHECK(trial["layers"] == command["layers"]);  // every coefficient
}

TEST_CASE("a sweep spec with an unknown key is refused naming the key and its line",
          "[cli][sweep]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "typo.toml",
                            "name = \"t\"\n[data]\nmissions = [\"m\"]\n"
                            "rate = 10\n[train]\nepoch = 5\n");
  auto r =
      run_anemone({"--db", (dir / "a.db").string(), "sweep", "plan", (dir / "typo.toml").string()});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("line 6") != std::string::npos);
  CHECK(r.err.find("'epoch'") != std::string::npos);
}

TEST_CASE("a per-mission sweep reports how each mission's best configuration transfers",
          "[cli][sweep]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "per.toml", R"(name = "per"
[data]
missions = ["transit", "approach"]
rate = 10
)" + sample_imports() + R"([train]
epochs = 5
window = 200
[grid]
hidden = ["2", "4"]
[cv]
folds = 2
per_mission = true
[eval]
horizons = [5]
)");
  const auto db = dir / "a.db";
  auto r = run_anemone({"--db", db.string(), "sweep", "run", (dir / "per.toml").string(),
                        "--workers", "2", "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(nlohmann::json::parse(r.out)["done"] == 2 * 2 * 2);  // configurations x missions x folds
  const auto j = sweep_results(db);
  REQUIRE(j["transfer"].size() == 2);
  for (const auto& row : j["transfer"]) {
    for (const char* m : {"transit", "approach"}) CHECK(row["scores"][m].get<double>() > 0);
  }
  // A mission's own score is its cross-validated mean: the ranking's value for that mission.
  CHECK(j["transfer"][0]["mission"] == "transit");
  auto text = run_anemone({"--db", db.string(), "sweep", "results"});
  CHECK(text.out.find("transfer:") != std::string::npos);
  // The report's transfer table has the same numbers (one code: sweeps::transfer_table).
  const auto report_dir = dir / "report";
  auto rep =
      run_anemone({"--db", db.string(), "report", "--out", report_dir.string(), "--format", "csv"});
  INFO(rep.err);
  REQUIRE(rep.exit_code == 0);
  const auto table = csv_records(anemone::test::read_file(report_dir / "csv/transfer.csv"));
  REQUIRE(table.size() == 3);
  CHECK(table[0][2] == "scored on transit");
  for (std::size_t row = 0; row < 2; ++row) {
    CHECK(table[row + 1][0] == j["transfer"][row]["mission"].get<std::string>());
    CHECK(table[row + 1][1] == j["transfer"][row]["label"].get<std::string>());
    CHECK(std::stod(table[row + 1][2]) == j["transfer"][row]["scores"]["transit"].get<double>());
    CHECK(std::stod(table[row + 1][3]) == j["transfer"][row]["scores"]["approach"].get<double>());
  }
}

namespace {

// A fast spec on the committed sample missions; `extra` is appended.
std::string fast_spec(const std::string& extra) {
  return R"(name = "fast"
[data]
missions = ["transit", "approach"]
rate = 10
)" + sample_imports() +
         R"([train]
epochs = 5
window = 200
[grid]
hidden = ["2", "4"]
[cv]
scheme = "train_test"
train = ["transit"]
test = ["approach"]
)" + extra;
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("an edited spec is a new sweep that reuses every trial already done", "[cli][sweep]") {
  anemone::test::TempDir dir;
  const auto db = dir / "a.db";
  anemone::test::write_file(dir / "a.toml", fast_spec("seeds = [1, 2]\n"));
  auto first =
      run_anemone({"--db", db.string(), "sweep", "run", (dir / "a.toml").string(), "--json"});
  INFO(first.err);
  REQUIRE(first.exit_code == 0);
  CHECK(count(first.err, "done ") == 4);
  const auto before = metrics_by_key(sweep_results(db));
  anemone::test::write_file(dir / "b.toml", fast_spec("seeds = [1, 2, 3]\n"));
  auto second =
      run_anemone({"--db", db.string(), "sweep", "run", (dir / "b.toml").string(), "--json"});
  INFO(second.err);
  REQUIRE(second.exit_code == 0);
  const auto j = nlohmann::json::parse(second.out);
  CHECK(j["sweep_id"] != nlohmann::json::parse(first.out)["sweep_id"]);
  CHECK(j["done"] == 6);
  CHECK(count(second.err, "done ") == 2);  // only the two seed-3 trials trained
  const auto after = metrics_by_key(sweep_results(db));
  for (const auto& [key, metrics] : before) CHECK(after.at(key) == metrics);
  auto list = run_anemone({"--db", db.string(), "sweep", "list", "--json"});
  CHECK(nlohmann::json::parse(list.out)["sweeps"].size() == 2);
}

TEST_CASE("a sweep refuses results of another kernel build", "[cli][sweep]") {
  anemone::test::TempDir dir;
  const auto db = dir / "a.db";
  anemone::test::write_file(dir / "a.toml", fast_spec(""));
  auto first = run_anemone({"--db", db.string(), "sweep", "run", (dir / "a.toml").string()});
  REQUIRE(first.exit_code == 0);
  const auto j = sweep_results(db);
  const std::string build = j["trials"][0]["kernels"];
  // The other build than the one that ran (generic when AVX-512 ran; on a machine without
  // AVX-512 both runs are generic and the refusal cannot be provoked).
  if (build != "avx512") SUCCEED("this CPU runs the generic build only");
  if (build == "avx512") {
    ::setenv("ANEMONE_SIMD", "generic", 1);
    auto other = run_anemone({"--db", db.string(), "sweep", "run", (dir / "a.toml").string()});
    ::unsetenv("ANEMONE_SIMD");
    CHECK(other.exit_code == 1);
    CHECK(other.err.find("avx512") != std::string::npos);
    CHECK(other.err.find("generic") != std::string::npos);
  }
}

TEST_CASE("[eval] predictor = \"disturbance\" scores each trial as eval --predictor does",
          "[cli][sweep]") {
  anemone::test::TempDir dir;
  const auto db = dir / "a.db";
  const std::string eval_table = "[eval]\nhorizons = [5]\npredictor = \"disturbance\"\npast = 10\n";
  anemone::test::write_file(dir / "d.toml", fast_spec(eval_table));
  auto r = run_anemone({"--db", db.string(), "sweep", "run", (dir / "d.toml").string(), "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = sweep_results(db);
  REQUIRE(j["trials"].size() == 2);
  const auto& trial = j["trials"][0];
  const auto file = dir / "t.model";
  REQUIRE(run_anemone({"--db", db.string(), "sweep", "export-model", "--trial",
                       trial["key"].get<std::string>(), "--out", file.string()})
              .exit_code == 0);
  auto e =
      run_anemone({"--db", db.string(), "eval", "--model", file.string(), "--mission", "approach",
                   "--horizon", "5", "--predictor", "disturbance", "--past", "10", "--json"});
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  const auto ej = nlohmann::json::parse(e.out);
  CHECK(ej["predictor"] == "disturbance");
  for (const char* out : {"depth", "heading"}) {
    INFO(out);
    CHECK(trial["metrics"]["5"][out]["rmse"].get<double>() ==
          ej["outputs"][out]["rmse"].get<double>());
  }
  // The same spec with the anchor predictor is another sweep whose metrics differ.
  anemone::test::write_file(dir / "a.toml", fast_spec("[eval]\nhorizons = [5]\n"));
  REQUIRE(run_anemone({"--db", db.string(), "sweep", "run", (dir / "a.toml").string()}).exit_code ==
          0);
  auto list = run_anemone({"--db", db.string(), "sweep", "list", "--json"});
  CHECK(nlohmann::json::parse(list.out)["sweeps"].size() == 2);
}

TEST_CASE("sweep plan estimates every configuration from a calibration and bounds the total",
          "[cli][sweep]") {
  anemone::test::TempDir dir;
  const auto spec = small_copy(dir.path(), "small.toml", "20");
  auto r = run_anemone({"--db", (dir / "a.db").string(), "sweep", "plan", spec.string(),
                        "--workers", "2", "--calibration-epochs", "2", "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  const auto& configs = j["configuration_list"];
  REQUIRE(configs.size() == j["configurations"].get<std::size_t>());
  REQUIRE(configs.size() >= 2);
  double cpu = 0;
  for (const auto& c : configs) {
    INFO(c.dump());
    CHECK(c["epochs"] == 20);
    CHECK(c["parameters"].get<int>() > 0);
    CHECK(c["epoch_s"].get<double>() > 0);
    // A trial at all its epochs: the epochs' time plus the fixed set-up and evaluation.
    CHECK(c["trial_s"].get<double>() >= 20 * c["epoch_s"].get<double>());
    CHECK(!c["label"].get<std::string>().empty());
    cpu += c["trial_s"].get<double>();
  }
  const double share = j["epoch_share"].get<double>();
  CHECK(share > 0);
  CHECK(share <= 1);
  CHECK(j["estimated_s"].get<double>() <= j["upper_bound_s"].get<double>());
  // The bound covers every trial of every configuration on 2 workers.
  const double trials_per_config =
      static_cast<double>(j["trials"].get<int>()) / static_cast<double>(configs.size());
  CHECK(j["upper_bound_s"].get<double>() >= cpu * trials_per_config / 2 * 0.999);
  CHECK(j["estimated_cpu_s"].get<double>() == Approx(2 * j["estimated_s"].get<double>()));
}

TEST_CASE("tied configurations share a rank in sweep results and in the report, which agree",
          "[cli][sweep][rank]") {
  // online-lr is the online trainer's: under the batch trainer two values train the same model,
  // so hidden=2 (and hidden=4) ties with itself. Before, sweep results numbered a tie 1, 2 while
  // the report gave it 1, 1.
  anemone::test::TempDir dir;
  const std::string head = R"(name = "tie"
[data]
missions = ["transit", "approach"]
rate = 10
)" + sample_imports() + R"([train]
epochs = 20
window = 200
[grid]
hidden = ["2", "4"]
online-lr = [0.01, 0.02]
[cv]
scheme = "train_test"
train = ["transit"]
test = ["approach"]
)";
  anemone::test::write_file(dir / "tie.toml", head);
  const auto db = dir / "a.db";
  REQUIRE(run_anemone({"--db", db.string(), "-q", "sweep", "run", (dir / "tie.toml").string()})
              .exit_code == 0);

  const auto j = sweep_results(db);
  REQUIRE(j["ranking"].size() == 4);
  std::map<std::string, int> ranks;  // label -> rank, from --json
  for (const auto& r : j["ranking"]) ranks[r["label"]] = r["rank"].get<int>();
  CHECK(ranks["hidden=2 online-lr=0.01"] == ranks["hidden=2 online-lr=0.02"]);
  CHECK(ranks["hidden=4 online-lr=0.01"] == ranks["hidden=4 online-lr=0.02"]);
  CHECK(j["ranking"][0]["mean"] == j["ranking"][1]["mean"]);
  std::vector<int> in_order;
  for (const auto& r : j["ranking"]) in_order.push_back(r["rank"].get<int>());
  CHECK(in_order == std::vector<int>{1, 1, 3, 3});
  // nrmse (the default rank_by) is lower-better: the lower mean first.
  CHECK(j["ranking"][0]["mean"].get<double>() < j["ranking"][2]["mean"].get<double>());

  // The text prints the same ranks.
  auto r = run_anemone({"--db", db.string(), "sweep", "results"});
  REQUIRE(r.exit_code == 0);
  for (const auto& [label, rank] : ranks) {
    INFO(r.out);
    CHECK_THAT(r.out, Catch::Contains("\n   " + std::to_string(rank) + "  " + label + " "));
  }

  // The report's architecture table (its CSV) gives every configuration the same rank.
  r = run_anemone(
      {"--db", db.string(), "report", "--out", (dir / "rep").string(), "--format", "csv"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto table = csv_records(anemone::test::read_file(dir / "rep/csv/architectures.csv"));
  REQUIRE(!table.empty());
  REQUIRE(table[0].back() == "Rank");
  int compared = 0;
  for (std::size_t row = 1; row < table.size(); ++row) {
    std::string label = table[row][0];
    if (const auto dagger = label.find(" \u2020"); dagger != std::string::npos)
      label.erase(dagger);                 // flagged: a naive baseline beats it
    if (!ranks.contains(label)) continue;  // a baseline
    INFO(label);
    CHECK(table[row].back() == std::to_string(ranks[label]));
    ++compared;
  }
  CHECK(compared == 4);

  // fit_pct is higher-better: ranked by it, the higher mean comes first.
  const std::string by_fit = head + "[report]\nrank_by = { metric = \"fit_pct\" }\n";
  anemone::test::write_file(dir / "fit.toml", by_fit);
  REQUIRE(run_anemone({"--db", db.string(), "-q", "sweep", "run", (dir / "fit.toml").string()})
              .exit_code == 0);
  const auto f = sweep_results(db);
  REQUIRE(f["rank_by"]["metric"] == "fit_pct");
  REQUIRE(f["ranking"].size() == 4);
  CHECK(f["ranking"][0]["rank"] == 1);
  CHECK(f["ranking"][2]["rank"] == 3);
  CHECK(f["ranking"][0]["mean"].get<double>() > f["ranking"][2]["mean"].get<double>());
}
