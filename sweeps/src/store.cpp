#include "anemone/sweeps/store.hpp"

#include <signal.h>
#include <unistd.h>
#include <algorithm>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <fstream>

#include "anemone/schema/clock.hpp"
#include "anemone/schema/error.hpp"

namespace anemone::sweeps {
namespace {

std::span<const std::byte> bytes_of(const std::string& s) {
  return {reinterpret_cast<const std::byte*>(s.data()), s.size()};
}

std::string blob_text(const schema::Statement& s, int column) {
  auto b = s.column_blob(column);
  return {reinterpret_cast<const char*>(b.data()), b.size()};
}

// A JSON column; `what` names it in the Error when the stored text is not JSON (a damaged row:
// one of them made every command on the sweep print nlohmann's raw parse error).
nlohmann::json json_column(const schema::Statement& s, int column, const std::string& what) {
  if (s.is_null(column)) return nullptr;
  auto parsed = nlohmann::json::parse(s.column_text(column), nullptr, false);
  if (parsed.is_discarded()) {
    throw Error(what +
                " is damaged in the database (not JSON): restore the database from a backup, or "
                "delete that sweep (anemone sweep delete)");
  }
  return parsed;
}

// A process on this host that is gone: kill(pid, 0) says no such process, or the process is a
// zombie (dead, not yet reaped: its parent has not waited for it). A killed MPI job leaves rank 0
// (whose PID holds every lease) a zombie for a while: mpirun exits without reaping it, and the
// orphan waits for init (1.5 s on this machine's init).
bool process_gone(std::int64_t pid) {
  if (pid <= 0) return false;
  if (::kill(static_cast<pid_t>(pid), 0) != 0) return errno == ESRCH;
  // /proc/PID/stat: "PID (COMM) STATE ...", COMM may hold spaces and parentheses.
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string text;
  std::getline(stat, text);
  const auto close = text.rfind(')');
  if (close == std::string::npos || close + 2 >= text.size()) return false;
  const char state = text[close + 2];
  return state == 'Z' || state == 'X';
}

constexpr const char* kSweepColumns =
    "id, name, spec_path, spec_text, spec_json, datasets, folds, kernels, state, created_at, "
    "coalesce(finished_at, ''), coalesce(parent, '')";

SweepRecord read_sweep(const schema::Statement& s) {
  SweepRecord r;
  r.id = s.column_text(0);
  r.name = s.column_text(1);
  r.spec_path = s.column_text(2);
  r.spec_text = s.column_text(3);
  const std::string sweep = "sweep " + r.id;
  r.spec_json = json_column(s, 4, sweep + "'s spec");
  r.datasets = json_column(s, 5, sweep + "'s datasets");
  r.folds = json_column(s, 6, sweep + "'s folds");
  r.kernels = s.column_text(7);
  r.state = parse_sweep_state(s.column_text(8));
  r.created_at = s.column_text(9);
  r.finished_at = s.column_text(10);
  r.parent = s.column_text(11);
  return r;
}

}  // namespace

std::string_view to_string(TrialState state) {
  switch (state) {
    case TrialState::Pending:
      return "pending";
    case TrialState::Running:
      return "running";
    case TrialState::Done:
      return "done";
    case TrialState::Failed:
      return "failed";
  }
  return "pending";
}

TrialState parse_trial_state(std::string_view text) {
  if (text == "pending") return TrialState::Pending;
  if (text == "running") return TrialState::Running;
  if (text == "done") return TrialState::Done;
  if (text == "failed") return TrialState::Failed;
  throw Error("unknown trial state '" + std::string(text) +
              "' (expected pending, running, done or failed)");
}

std::string_view to_string(SweepState state) {
  switch (state) {
    case SweepState::Active:
      return "active";
    case SweepState::Cancelled:
      return "cancelled";
    case SweepState::Finished:
      return "finished";
  }
  return "active";
}

SweepState parse_sweep_state(std::string_view text) {
  if (text == "active") return SweepState::Active;
  if (text == "cancelled") return SweepState::Cancelled;
  if (text == "finished") return SweepState::Finished;
  throw Error("unknown sweep state '" + std::string(text) +
              "' (expected active, cancelled or finished)");
}

std::string WorkerId::text() const {
  return host + ":" + std::to_string(pid) + ":" + std::to_string(thread);
}

WorkerId WorkerId::self(int thread) {
  char name[256] = {};
  ::gethostname(name, sizeof name - 1);
  return {name, static_cast<std::int64_t>(::getpid()), thread};
}

void TrialStore::register_sweep(const SweepRecord& sweep, const std::vector<TrialSpec>& trials) {
  schema::Transaction tx(db_);
  {
    auto s = db_.prepare("SELECT kernels FROM sweeps WHERE id = ?");
    s.bind(1, sweep.id);
    if (s.step() && s.column_text(0) != sweep.kernels) {
      throw Error("sweep " + sweep.id + " holds results of the " + s.column_text(0) +
                  " kernel build and this anemone runs the " + sweep.kernels +
                  " build, which rounds differently: results of two builds are never mixed in "
                  "one sweep (run it with the " +
                  s.column_text(0) + " build, or delete the sweep)");
    }
  }
  auto insert_sweep = db_.prepare(
      "INSERT INTO sweeps (id, name, spec_path, spec_text, spec_json, datasets, folds, kernels, "
      "state, created_at, parent) VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'active', ?, nullif(?, '')) "
      "ON CONFLICT (id) DO UPDATE SET spec_path = excluded.spec_path, "
      "state = CASE WHEN state = 'cancelled' THEN 'active' ELSE state END");
  insert_sweep.bind(1, sweep.id)
      .bind(2, sweep.name)
      .bind(3, sweep.spec_path)
      .bind(4, sweep.spec_text)
      .bind(5, sweep.spec_json.dump())
      .bind(6, sweep.datasets.dump())
      .bind(7, sweep.folds.dump())
      .bind(8, sweep.kernels)
      .bind(9, utc_now_iso8601())
      .bind(10, sweep.parent);
  insert_sweep.run();
  auto insert_trial = db_.prepare(
      "INSERT OR IGNORE INTO trials (key, configuration, fold, seed, train_command) "
      "VALUES (?, ?, ?, ?, ?)");
  auto link = db_.prepare(
      "INSERT OR IGNORE INTO sweep_trials (sweep_id, ordinal, trial_key, fold_index, cost) "
      "VALUES (?, ?, ?, ?, ?)");
  auto other_build =
      db_.prepare("SELECT kernels FROM trials WHERE key = ? AND state = 'done' AND kernels != ?");
  for (std::size_t i = 0; i < trials.size(); ++i) {
    const auto& t = trials[i];
    other_build.reset();
    other_build.bind(1, t.key).bind(2, sweep.kernels);
    if (other_build.step()) {
      throw Error("trial " + t.key.substr(0, 12) + " was computed with the " +
                  other_build.column_text(0) + " kernel build; this anemone runs the " +
                  sweep.kernels + " build: results of two builds are never mixed in one sweep");
    }
    nlohmann::json fold = t.fold.to_json();
    insert_trial.reset();
    insert_trial.bind(1, t.key)
        .bind(2, nlohmann::json(t.resolved).dump())
        .bind(3, fold.dump())
        .bind(4, static_cast<std::int64_t>(t.seed))
        .bind(5, t.train_command);
    insert_trial.run();
    link.reset();
    link.bind(1, sweep.id)
        .bind(2, static_cast<std::int64_t>(i))
        .bind(3, t.key)
        .bind(4, t.fold.index)
        .bind(5, t.cost);
    link.run();
  }
  tx.commit();
}

std::optional<SweepRecord> TrialStore::find_sweep(const std::string& id_or_prefix) {
  auto s = db_.prepare(std::string("SELECT ") + kSweepColumns +
                       " FROM sweeps WHERE substr(id, 1, length(?1)) = ?1 ORDER BY id");
  s.bind(1, id_or_prefix);
  if (!s.step()) return std::nullopt;
  SweepRecord r = read_sweep(s);
  if (s.step()) {
    throw Error("sweep id prefix '" + id_or_prefix +
                "' is ambiguous: give more characters (anemone sweep list)");
  }
  return r;
}

SweepRecord TrialStore::get_sweep(const std::string& id_or_prefix) {
  if (id_or_prefix.empty()) {
    auto s = db_.prepare(std::string("SELECT ") + kSweepColumns +
                         " FROM sweeps ORDER BY created_at DESC, rowid DESC LIMIT 1");
    if (!s.step()) {
      throw Error("no sweep in " + db_.path().string() + " (start one with anemone sweep run)");
    }
    return read_sweep(s);
  }
  auto r = find_sweep(id_or_prefix);
  if (!r) {
    throw Error("no sweep '" + id_or_prefix + "' in " + db_.path().string() +
                " (anemone sweep list shows them)");
  }
  return *r;
}

std::vector<SweepRecord> TrialStore::list_sweeps() {
  std::vector<SweepRecord> out;
  auto s = db_.prepare(std::string("SELECT ") + kSweepColumns +
                       " FROM sweeps ORDER BY created_at, rowid");
  while (s.step()) out.push_back(read_sweep(s));
  return out;
}

SweepState TrialStore::sweep_state(const std::string& id) {
  auto s = db_.prepare("SELECT state FROM sweeps WHERE id = ?");
  s.bind(1, id);
  if (!s.step()) throw Error("no sweep '" + id + "' in " + db_.path().string());
  return parse_sweep_state(s.column_text(0));
}

SweepSpec stored_spec(const SweepRecord& sweep) {
  const std::filesystem::path path(sweep.spec_path);
  return parse_sweep_spec(sweep.spec_text, sweep.spec_path,
                          path.has_parent_path() ? path.parent_path() : ".");
}

void TrialStore::set_sweep_state(const std::string& id, SweepState state) {
  auto s = db_.prepare(
      "UPDATE sweeps SET state = ?, finished_at = CASE WHEN ? = 'finished' THEN ? ELSE "
      "finished_at END WHERE id = ?");
  s.bind(1, to_string(state)).bind(2, to_string(state)).bind(3, utc_now_iso8601()).bind(4, id);
  s.run();
}

void TrialStore::delete_sweep(const std::string& id) {
  schema::Transaction tx(db_);
  db_.prepare("DELETE FROM sweep_trials WHERE sweep_id = ?").bind(1, id).run();
  db_.prepare("DELETE FROM sweeps WHERE id = ?").bind(1, id).run();
  db_.exec("DELETE FROM trials WHERE key NOT IN (SELECT trial_key FROM sweep_trials)");
  tx.commit();
}

TrialCounts TrialStore::counts(const std::string& sweep_id) {
  auto s = db_.prepare(
      "SELECT t.state, count(*) FROM sweep_trials st JOIN trials t ON t.key = st.trial_key "
      "WHERE st.sweep_id = ? GROUP BY t.state");
  s.bind(1, sweep_id);
  TrialCounts c;
  while (s.step()) {
    const std::int64_t n = s.column_int(1);
    switch (parse_trial_state(s.column_text(0))) {
      case TrialState::Pending:
        c.pending = n;
        break;
      case TrialState::Running:
        c.running = n;
        break;
      case TrialState::Done:
        c.done = n;
        break;
      case TrialState::Failed:
        c.failed = n;
        break;
    }
  }
  return c;
}

std::int64_t TrialStore::abandoned(const std::string& sweep_id) {
  auto s = db_.prepare(
      "SELECT coalesce(t.host, ''), coalesce(t.pid, 0) FROM sweep_trials st JOIN trials t ON "
      "t.key = st.trial_key WHERE st.sweep_id = ? AND t.state = 'running'");
  s.bind(1, sweep_id);
  const std::string host = WorkerId::self(0).host;
  std::int64_t n = 0;
  while (s.step()) n += s.column_text(0) == host && process_gone(s.column_int(1));
  return n;
}

std::int64_t TrialStore::live(const std::string& sweep_id) {
  const std::int64_t running = counts(sweep_id).running;
  return running > 0 ? running - abandoned(sweep_id) : 0;
}

TrialStore::Recent TrialStore::finished_since(const std::string& sweep_id, double seconds) {
  auto s = db_.prepare(
      "SELECT count(*), (julianday('now') - min(julianday(t.finished_at) - "
      "coalesce(t.seconds, 0) / 86400.0)) * 86400.0 "
      "FROM sweep_trials st JOIN trials t ON t.key = st.trial_key "
      "WHERE st.sweep_id = ? AND t.state IN ('done', 'failed') AND t.finished_at >= ?");
  const auto since = std::chrono::system_clock::now() -
                     std::chrono::duration_cast<std::chrono::system_clock::duration>(
                         std::chrono::duration<double>(seconds));
  s.bind(1, sweep_id)
      .bind(2, iso8601_from_ns(
                   std::chrono::duration_cast<std::chrono::nanoseconds>(since.time_since_epoch())
                       .count()));
  s.step();
  Recent r;
  r.trials = s.column_int(0);
  if (r.trials > 0) r.span_s = std::clamp(s.column_double(1), 1.0, seconds);
  return r;
}

std::optional<ClaimedTrial> TrialStore::claim(const std::string& sweep_id, const WorkerId& worker,
                                              double lease_s) {
  schema::Transaction tx(db_);
  auto s = db_.prepare(
      "SELECT t.key, t.state, coalesce(t.host, ''), coalesce(t.pid, 0), "
      "coalesce(t.heartbeat_ns, 0) FROM sweep_trials st JOIN trials t ON t.key = st.trial_key "
      "WHERE st.sweep_id = ? AND t.state IN ('pending', 'running') "
      "ORDER BY st.cost DESC, st.ordinal");
  s.bind(1, sweep_id);
  const std::int64_t now = unix_now_ns();
  std::optional<std::string> key;
  while (s.step()) {
    if (parse_trial_state(s.column_text(1)) == TrialState::Pending) {
      key = s.column_text(0);
      break;
    }
    const bool same_host = s.column_text(2) == worker.host;
    const std::int64_t pid = s.column_int(3);
    const bool dead = same_host && pid != worker.pid && process_gone(pid);
    const bool expired = static_cast<double>(now - s.column_int(4)) * 1e-9 > lease_s;
    if (dead || expired) {
      key = s.column_text(0);
      break;
    }
  }
  if (!key) return std::nullopt;
  auto update = db_.prepare(
      "UPDATE trials SET state = 'running', worker = ?, host = ?, pid = ?, heartbeat_ns = ?, "
      "attempts = attempts + 1, started_at = ? WHERE key = ?");
  update.bind(1, worker.text())
      .bind(2, worker.host)
      .bind(3, worker.pid)
      .bind(4, now)
      .bind(5, utc_now_iso8601())
      .bind(6, *key);
  update.run();
  ClaimedTrial claimed{*key, ""};
  auto ck = db_.prepare("SELECT checkpoint FROM trials WHERE key = ? AND checkpoint IS NOT NULL");
  ck.bind(1, *key);
  if (ck.step()) claimed.checkpoint = blob_text(ck, 0);
  tx.commit();
  return claimed;
}

bool TrialStore::heartbeat(const std::string& key, const WorkerId& worker) {
  auto s = db_.prepare(
      "UPDATE trials SET heartbeat_ns = ? WHERE key = ? AND state = 'running' AND worker = ?");
  s.bind(1, unix_now_ns()).bind(2, key).bind(3, worker.text());
  s.run();
  return db_.changes() == 1;
}

void TrialStore::save_checkpoint(const std::string& key, const WorkerId& worker,
                                 const std::string& bytes) {
  auto s = db_.prepare(
      "UPDATE trials SET checkpoint = ?, heartbeat_ns = ? WHERE key = ? AND state = 'running' "
      "AND worker = ?");
  s.bind_blob(1, bytes_of(bytes)).bind(2, unix_now_ns()).bind(3, key).bind(4, worker.text());
  s.run();
}

bool TrialStore::finish(const std::string& key, const WorkerId& worker, const TrialOutcome& outcome,
                        double seconds) {
  auto s = db_.prepare(
      "UPDATE trials SET state = ?, reason = ?, result = ?, curve = ?, model = ?, "
      "checkpoint = NULL, kernels = ?, seconds = ?, finished_at = ?, worker = NULL, "
      "heartbeat_ns = NULL WHERE key = ? AND state = 'running' AND worker = ?");
  s.bind(1, to_string(outcome.done ? TrialState::Done : TrialState::Failed));
  if (outcome.done) {
    s.bind_null(2);
  } else {
    s.bind(2, outcome.reason);
  }
  if (outcome.result.is_null()) {
    s.bind_null(3);
  } else {
    s.bind(3, outcome.result.dump());
  }
  if (outcome.curve.is_null()) {
    s.bind_null(4);
  } else {
    s.bind(4, outcome.curve.dump());
  }
  if (outcome.done) {
    s.bind_blob(5, bytes_of(outcome.model));
  } else {
    s.bind_null(5);
  }
  s.bind(6, std::string(analysis::kernel_build()))
      .bind(7, seconds)
      .bind(8, utc_now_iso8601())
      .bind(9, key)
      .bind(10, worker.text());
  s.run();
  return db_.changes() > 0;
}

void TrialStore::release(const std::string& key, const WorkerId& worker) {
  auto s = db_.prepare(
      "UPDATE trials SET state = 'pending', worker = NULL, heartbeat_ns = NULL "
      "WHERE key = ? AND state = 'running' AND worker = ?");
  s.bind(1, key).bind(2, worker.text());
  s.run();
}

std::vector<TrialRecord> TrialStore::trials(const std::string& sweep_id) {
  auto s = db_.prepare(
      "SELECT t.key, st.ordinal, st.fold_index, t.state, coalesce(t.reason, ''), "
      "t.configuration, t.fold, t.seed, t.train_command, t.kernels, t.result, t.curve, "
      "coalesce(t.seconds, 0), t.attempts FROM sweep_trials st JOIN trials t ON t.key = "
      "st.trial_key WHERE st.sweep_id = ? ORDER BY st.ordinal");
  s.bind(1, sweep_id);
  std::vector<TrialRecord> out;
  while (s.step()) {
    TrialRecord r;
    r.key = s.column_text(0);
    r.ordinal = static_cast<int>(s.column_int(1));
    r.fold_index = static_cast<int>(s.column_int(2));
    r.state = parse_trial_state(s.column_text(3));
    r.reason = s.column_text(4);
    const std::string trial = "trial " + r.key.substr(0, 12) + " of sweep " + sweep_id;
    r.configuration = json_column(s, 5, trial + ": its configuration");
    r.fold = json_column(s, 6, trial + ": its fold");
    r.seed = static_cast<std::uint64_t>(s.column_int(7));
    r.train_command = s.column_text(8);
    r.kernels = s.column_text(9);
    r.result = json_column(s, 10, trial + ": its result");
    r.curve = json_column(s, 11, trial + ": its learning curve");
    r.seconds = s.column_double(12);
    r.attempts = static_cast<int>(s.column_int(13));
    out.push_back(std::move(r));
  }
  return out;
}

std::string TrialStore::model(const std::string& key_or_prefix, std::string* full_key) {
  auto s = db_.prepare(
      "SELECT key, state, model FROM trials WHERE substr(key, 1, length(?1)) = ?1 ORDER BY key");
  s.bind(1, key_or_prefix);
  if (!s.step()) {
    throw Error("no trial '" + key_or_prefix + "' in " + db_.path().string() +
                " (anemone sweep results lists the keys)");
  }
  const std::string key = s.column_text(0);
  const TrialState state = parse_trial_state(s.column_text(1));
  std::string bytes = s.is_null(2) ? "" : blob_text(s, 2);
  if (s.step()) {
    throw Error("trial key prefix '" + key_or_prefix + "' is ambiguous: give more characters");
  }
  if (state != TrialState::Done || bytes.empty()) {
    throw Error("trial " + key.substr(0, 12) + " is " + std::string(to_string(state)) +
                ": only a done trial has a model");
  }
  if (full_key) *full_key = key;
  return bytes;
}

}  // namespace anemone::sweeps
