// The sweep runner in this process (the CLI tests run it through the anemone binary): worker
// threads, each with its own connection, claiming trials, saving checkpoints and storing results
// at once. ThreadSanitizer runs this suite (scripts/sanitize.sh tsan), so these tests are what
// puts the runner's threads under it; they check results as well, not only that nothing races.
#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <catch2/catch.hpp>

#include "anemone/schema/database.hpp"
#include "anemone/sweeps/executor.hpp"
#include "anemone/sweeps/runner.hpp"
#include "anemone/sweeps/spec.hpp"
#include "anemone/sweeps/store.hpp"
#include "support.hpp"

namespace sw = anemone::sweeps;
namespace schema = anemone::schema;

namespace {

// sample_missions/sweeps/small.toml cut to 4 short trials (2 hidden sizes x 2 seeds), from a
// random start (the linear start's observer costs ten times the training under the sanitizers,
// and this tests the runner, not the trainer).
const char* const kSpec = R"(name = "runner"
[data]
missions = ["transit", "approach"]
inputs = ["tau_x", "tau_z", "tau_N"]
outputs = ["depth", "heading"]
rate = 10
[[data.import]]
mission = "transit"
mapping = "../mappings/sample_rov.toml"
dir = "../transit"
[[data.import]]
mission = "approach"
mapping = "../mappings/sample_rov.toml"
dir = "../approach"
[train]
init = "random"
window = 200
batch-windows = 4
epochs = 40
patience = 0
[grid]
hidden = ["2", "3"]
[cv]
scheme = "train_test"
train = ["transit"]
test = ["approach"]
seeds = [1, 2]
[eval]
horizons = [2]
)";

sw::SweepSpec spec() {
  return sw::parse_sweep_spec(kSpec, "runner.toml",
                              anemone::test::source_dir() / "sample_missions" / "sweeps");
}

// Runs the spec on a new database at `db_path` with `options`; returns the counts.
sw::TrialCounts run(const std::filesystem::path& db_path, const sw::RunOptions& options) {
  auto db = schema::Database::open(db_path);
  const sw::PreparedSweep prepared = sw::prepare_sweep(db, spec());
  return sw::run_sweep(db.path(), prepared, options);
}

// Every trial's metrics, by key, as JSON text (compared bit for bit; the rest of a result holds
// wall times).
std::map<std::string, std::string> results(const std::filesystem::path& db_path) {
  auto db = schema::Database::open(db_path);
  sw::TrialStore store(db);
  std::map<std::string, std::string> out;
  for (const auto& t : store.trials(store.get_sweep("").id)) {
    INFO(t.key << ": " << sw::to_string(t.state) << " " << t.reason);
    CHECK(t.state == sw::TrialState::Done);
    REQUIRE(t.result.contains("metrics"));
    out[t.key] = t.result["metrics"].dump();
  }
  return out;
}

}  // namespace

TEST_CASE("two worker threads run every trial once, with the results of one worker",
          "[sweeps][runner]") {
  anemone::test::TempDir dir;
  sw::RunOptions one;
  const sw::TrialCounts a = run(dir / "one.db", one);
  CHECK(a.done == 4);
  CHECK(a.total() == 4);

  sw::RunOptions two;
  two.workers = 2;
  two.checkpoint_every_s = 0.01;  // checkpoints written while the other worker stores results
  std::atomic<int> progress_calls{0};
  two.progress = [&](const sw::Progress&) { ++progress_calls; };
  const sw::TrialCounts b = run(dir / "two.db", two);
  CHECK(b.done == 4);
  CHECK(b.total() == 4);
  CHECK(progress_calls.load() >= 1);

  const auto ra = results(dir / "one.db");
  const auto rb = results(dir / "two.db");
  CHECK(ra.size() == 4);
  CHECK(ra == rb);
}

TEST_CASE("a run stopped mid-trial resumes from its checkpoints to the uninterrupted results",
          "[sweeps][runner]") {
  anemone::test::TempDir dir;
  REQUIRE(run(dir / "reference.db", {}).done == 4);

  // Stopped from the start: no trial ends done or failed, all stay pending.
  std::atomic<bool> stop{true};
  sw::RunOptions options;
  options.workers = 2;
  options.checkpoint_every_s = 0.01;
  options.stop = &stop;
  const sw::TrialCounts none = run(dir / "s.db", options);
  CHECK(none.done + none.failed + none.running == 0);
  CHECK(none.pending == 4);

  // Stopped by a worker thread when it finishes its first trial, while the other trains: that
  // one checkpoints and goes back to pending.
  stop = false;
  options.log = [&](const std::string&) { stop = true; };
  const sw::TrialCounts part = run(dir / "s.db", options);
  CHECK(part.done >= 1);
  CHECK(part.done < 4);
  CHECK(part.failed + part.running == 0);
  CHECK(part.done + part.pending == 4);

  stop = false;
  options.log = {};
  const sw::TrialCounts rest = run(dir / "s.db", options);
  CHECK(rest.done == 4);
  CHECK(rest.total() == 4);
  CHECK(results(dir / "s.db") == results(dir / "reference.db"));
}

TEST_CASE("a damaged checkpoint is said in the log and its trial starts afresh to the same result",
          "[sweeps][runner]") {
  anemone::test::TempDir dir;
  REQUIRE(run(dir / "reference.db", {}).done == 4);
  // A trial claimed and put back with a checkpoint that is no model file.
  std::atomic<bool> stop{true};
  sw::RunOptions options;
  options.workers = 2;
  options.stop = &stop;
  REQUIRE(run(dir / "s.db", options).pending == 4);  // the sweep planned, nothing run
  {
    auto db = schema::Database::open(dir / "s.db");
    sw::TrialStore store(db);
    const std::string id = store.get_sweep("").id;
    const sw::WorkerId me = sw::WorkerId::self(0);
    const auto claimed = store.claim(id, me, 60.0);
    REQUIRE(claimed);
    store.save_checkpoint(claimed->key, me, "anemone, but not a model file");
    store.release(claimed->key, me);
  }
  std::vector<std::string> lines;
  std::mutex mutex;
  stop = false;
  options.log = [&](const std::string& line) {
    std::lock_guard<std::mutex> lock(mutex);
    lines.push_back(line);
  };
  CHECK(run(dir / "s.db", options).done == 4);
  std::size_t warned = 0;
  for (const auto& line : lines) {
    if (line.rfind("warning: trial ", 0) == 0 &&
        line.find("its checkpoint is damaged") != std::string::npos &&
        line.find("the trial starts afresh") != std::string::npos)
      ++warned;
  }
  CHECK(warned == 1);
  CHECK(results(dir / "s.db") == results(dir / "reference.db"));
}

TEST_CASE("a worker that lost its trial's lease cannot store its result over the new owner's",
          "[sweeps][runner]") {
  anemone::test::TempDir dir;
  std::atomic<bool> stop{true};
  sw::RunOptions options;
  options.stop = &stop;
  REQUIRE(run(dir / "s.db", options).pending == 4);  // the sweep planned, nothing run
  auto db = schema::Database::open(dir / "s.db");
  sw::TrialStore store(db);
  const std::string id = store.get_sweep("").id;
  // Worker a (another host) holds every trial; b takes one over once a's lease has expired.
  const sw::WorkerId a{"elsewhere", 1, 0};
  const sw::WorkerId b{"elsewhere", 2, 0};
  std::vector<std::string> held;
  for (int i = 0; i < 4; ++i) held.push_back(store.claim(id, a, 60.0)->key);
  CHECK_FALSE(store.claim(id, b, 60.0));        // every lease alive
  const auto taken = store.claim(id, b, -1.0);  // a's leases are older than -1 s: expired
  REQUIRE(taken);
  CHECK(taken->key == held.front());
  sw::TrialOutcome a_result;
  a_result.done = false;
  a_result.reason = "a's run";
  CHECK_FALSE(store.finish(taken->key, a, a_result, 1.0));  // lost: nothing stored
  CHECK_FALSE(store.heartbeat(taken->key, a));
  sw::TrialOutcome b_result;
  b_result.done = false;
  b_result.reason = "b's run";
  CHECK(store.finish(taken->key, b, b_result, 2.0));
  CHECK_FALSE(store.finish(taken->key, b, b_result, 2.0));  // finished: not twice
  CHECK(store.finish(held[1], a, a_result, 1.0));           // a's other trials are still a's
  for (const auto& t : store.trials(id)) {
    if (t.key == taken->key) {
      CHECK(t.state == sw::TrialState::Failed);
      CHECK(t.reason == "b's run");
    }
  }
}

// ---- The trial executor's lease heartbeat (executor.hpp) ----

namespace {

constexpr double kLease = 1.0;  // seconds; the heartbeat then beats every 1/3 s

// A planned sweep in which one trial is left to claim (the others set aside as failed), so that
// a claim by another worker can only take that one.
struct OneTrial {
  anemone::test::TempDir dir;
  std::optional<schema::Database> db, other_db;
  std::optional<sw::TrialStore> store, other;
  sw::PreparedSweep sweep;
  std::string key;

  OneTrial() {
    std::atomic<bool> stop{true};
    sw::RunOptions options;
    options.stop = &stop;
    REQUIRE(run(dir / "s.db", options).pending == 4);  // the sweep planned, nothing run
    db.emplace(schema::Database::open(dir / "s.db"));
    other_db.emplace(schema::Database::open(dir / "s.db"));
    store.emplace(*db);
    other.emplace(*other_db);
    sweep = sw::prepare_sweep(*db, spec());
    const sw::WorkerId aside{"elsewhere", 9, 0};
    sw::TrialOutcome set_aside;
    set_aside.reason = "set aside by the test";
    for (int i = 0; i < 3; ++i) {
      const auto c = store->claim(sweep.record.id, aside, 60.0);
      REQUIRE(c);
      REQUIRE(store->finish(c->key, aside, set_aside, 0.0));
    }
  }
  const sw::TrialSpec& trial() const {
    for (const auto& t : sweep.trials)
      if (t.key == key) return t;
    FAIL("no trial " << key);
    return sweep.trials.front();
  }
};

}  // namespace

TEST_CASE("a trial whose epoch outlasts its lease keeps it: the heartbeat does not wait for epochs",
          "[sweeps][executor]") {
  OneTrial s;
  const sw::WorkerId me{"here", 1, 0};
  const sw::WorkerId thief{"elsewhere", 2, 0};  // another host: only the lease's age counts
  const auto claimed = s.store->claim(s.sweep.record.id, me, kLease);
  REQUIRE(claimed);
  s.key = claimed->key;
  sw::BaselineCache baselines;
  const sw::TrialInputs inputs{s.sweep.spec, s.sweep.data, s.sweep.hashes, baselines, 120.0, {}};
  sw::LeaseHeartbeat heartbeat(s.dir / "s.db", s.sweep.record.id, sw::heartbeat_interval(kLease));
  bool stolen = false;
  int epochs = 0;
  sw::TrialTransport transport;
  transport.between_epochs = [&] {
    if (epochs++ == 0) {  // an epoch three leases long
      std::this_thread::sleep_for(std::chrono::duration<double>(3 * kLease));
      stolen = s.other->claim(s.sweep.record.id, thief, kLease).has_value();
    }
    return true;
  };
  transport.stop = [&] { return epochs >= 1; };
  SECTION("with the heartbeat the lease holds") {
    CHECK_FALSE(sw::run_claimed_trial(*s.store, me, *claimed, s.trial(), s.sweep.init_models,
                                      inputs, &heartbeat, transport));
    CHECK_FALSE(stolen);
    CHECK(heartbeat.renewals() >= 3);
    // Stopped: back to pending with its checkpoint, for the next claim.
    const auto again = s.other->claim(s.sweep.record.id, thief, 60.0);
    REQUIRE(again);
    CHECK(again->key == s.key);
    CHECK_FALSE(again->checkpoint.empty());
  }
  SECTION("without it (leases renewed only at epoch ends, as before) the lease expires") {
    CHECK_FALSE(sw::run_claimed_trial(*s.store, me, *claimed, s.trial(), s.sweep.init_models,
                                      inputs, nullptr, transport));
    CHECK(stolen);
  }
}

TEST_CASE("a trial whose lease was taken over stops at its next epoch and stores nothing",
          "[sweeps][executor]") {
  OneTrial s;
  const sw::WorkerId me{"here", 1, 0};
  const sw::WorkerId thief{"elsewhere", 2, 0};
  const auto claimed = s.store->claim(s.sweep.record.id, me, kLease);
  REQUIRE(claimed);
  s.key = claimed->key;
  sw::BaselineCache baselines;
  std::vector<std::string> lines;
  const sw::TrialInputs inputs{
      s.sweep.spec, s.sweep.data, s.sweep.hashes,
      baselines,    120.0,        [&](const std::string& line) { lines.push_back(line); }};
  sw::LeaseHeartbeat heartbeat(s.dir / "s.db", s.sweep.record.id, sw::heartbeat_interval(kLease));
  int epochs = 0;
  sw::TrialTransport transport;
  transport.between_epochs = [&] {
    if (epochs++ == 0) {
      REQUIRE(s.other->claim(s.sweep.record.id, thief, -1.0));  // taken over
      // Two beats: the heartbeat has found the lease gone.
      std::this_thread::sleep_for(2 * sw::heartbeat_interval(kLease) +
                                  std::chrono::milliseconds(50));
    }
    return true;
  };
  CHECK_FALSE(sw::run_claimed_trial(*s.store, me, *claimed, s.trial(), s.sweep.init_models, inputs,
                                    &heartbeat, transport));
  CHECK(epochs == 1);  // stopped quietly at the first epoch that saw the takeover
  CHECK(lines.empty());
  for (const auto& t : s.store->trials(s.sweep.record.id)) {
    if (t.key == s.key) CHECK(t.state == sw::TrialState::Running);  // the thief's
  }
  CHECK_FALSE(s.store->heartbeat(s.key, me));
  CHECK(s.store->heartbeat(s.key, thief));
}

TEST_CASE("a cancelled sweep is seen by the heartbeat within a beat", "[sweeps][executor]") {
  OneTrial s;
  sw::LeaseHeartbeat heartbeat(s.dir / "s.db", s.sweep.record.id, std::chrono::milliseconds(20));
  CHECK_FALSE(heartbeat.cancelled());
  s.store->set_sweep_state(s.sweep.record.id, sw::SweepState::Cancelled);
  for (int i = 0; i < 100 && !heartbeat.cancelled(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  CHECK(heartbeat.cancelled());
}
