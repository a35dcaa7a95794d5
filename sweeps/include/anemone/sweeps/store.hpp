#pragma once
// The trial store: sweeps and trials in the campaign database (schema/migrations/002_sweeps.sql).
// A trial row is shared by every sweep that asks for its key, so an edited spec reuses what is
// done. Trials move pending -> running (a worker's lease, renewed by heartbeats) -> done | failed;
// a lease whose process is gone (same host, PID no longer alive or a zombie not yet reaped) or
// whose heartbeat is older than the lease is taken over. The best-by-validation model is written in
// the same transaction as the result. Write transactions are short (one statement or two); nothing
// holds one while a trial trains.
//
// Threading: a TrialStore uses its Database on the calling thread only; give each worker thread
// its own connection (SQLite WAL: readers never block the writer).

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "anemone/schema/database.hpp"
#include "anemone/sweeps/trial.hpp"

namespace anemone::sweeps {

// A trial's state: pending -> running -> done | failed (the header says when each changes).
enum class TrialState { Pending, Running, Done, Failed };
// A sweep's state: active until every trial has ended (finished) or `sweep cancel` (cancelled;
// running the sweep again makes it active).
enum class SweepState { Active, Cancelled, Finished };
// The database's text ("pending", "running", "done", "failed"; "active", "cancelled",
// "finished"): the store and the JSON output speak it, the code compares the enums. parse_*
// throws Error naming the text for any other.
std::string_view to_string(TrialState state);
TrialState parse_trial_state(std::string_view text);
std::string_view to_string(SweepState state);
SweepState parse_sweep_state(std::string_view text);

// NOLINTNEXTLINE(bugprone-exception-escape): false positive for any struct with a json member
struct SweepRecord {
  std::string id;
  std::string name;
  std::string spec_path;
  std::string spec_text;
  nlohmann::json spec_json;
  nlohmann::json datasets;  // {mission: dataset hash}
  nlohmann::json folds;     // [Fold::to_json(), ...]
  std::string kernels;
  SweepState state = SweepState::Active;
  std::string created_at;
  std::string finished_at;
  std::string parent;  // retrain: the sweep whose best configurations this one retrains; or ""
};

struct TrialCounts {
  std::int64_t pending = 0;
  std::int64_t running = 0;
  std::int64_t done = 0;
  std::int64_t failed = 0;
  std::int64_t total() const { return pending + running + done + failed; }
};

// Who runs a trial: this host, this process, a worker number.
struct WorkerId {
  std::string host;
  std::int64_t pid = 0;
  int thread = 0;
  std::string text() const;  // "host:pid:thread"
  static WorkerId self(int thread);
};

struct ClaimedTrial {
  std::string key;
  std::string checkpoint;  // a model file's bytes to resume from; empty: start afresh
};

// One row of `sweep results`.
// NOLINTNEXTLINE(bugprone-exception-escape): false positive for any struct with a json member
struct TrialRecord {
  std::string key;
  int ordinal = 0;
  int fold_index = 0;
  TrialState state = TrialState::Pending;
  std::string reason;
  nlohmann::json configuration;  // resolved options
  nlohmann::json fold;
  std::uint64_t seed = 0;
  std::string train_command;
  std::string kernels;
  nlohmann::json result;  // null unless done (or failed after training)
  nlohmann::json curve;
  double seconds = 0.0;
  int attempts = 0;
};

// The spec a sweep was recorded with, parsed again (paths resolve beside its file).
SweepSpec stored_spec(const SweepRecord& sweep);

class TrialStore {
 public:
  // `db` must outlive the store.
  explicit TrialStore(schema::Database& db) : db_(db) {}

  // Records the sweep (when new) and links every trial in order, inserting unknown keys as
  // pending, in one transaction: after it returns every trial is in the database. Error when the
  // sweep already holds results of another kernel build (the two builds round differently).
  void register_sweep(const SweepRecord& sweep, const std::vector<TrialSpec>& trials);

  std::optional<SweepRecord> find_sweep(const std::string& id_or_prefix);
  // The named sweep (a unique prefix will do), or the latest when `id` is empty. Error naming
  // the database when there is none or the prefix is ambiguous.
  SweepRecord get_sweep(const std::string& id_or_prefix);
  std::vector<SweepRecord> list_sweeps();
  // The sweep's state alone: what workers poll.
  SweepState sweep_state(const std::string& id);
  void set_sweep_state(const std::string& id, SweepState state);
  // Deletes the sweep and every trial no other sweep asks for.
  void delete_sweep(const std::string& id);

  TrialCounts counts(const std::string& sweep_id);
  // Running trials of the sweep whose lease belongs to a process of this host that is gone (a
  // killed sweep, a crashed MPI job: rank 0's PID holds its leases): the next claim() takes them
  // over at once. Leases of other hosts are not counted (their processes cannot be checked).
  std::int64_t abandoned(const std::string& sweep_id);
  // Running trials of the sweep not known abandoned: another process may be training them.
  std::int64_t live(const std::string& sweep_id);
  // Trials of the sweep that finished (done or failed) in the last `seconds`, by finished_at,
  // and the seconds they span: from the earliest one's start (finished_at - its seconds), at
  // most `seconds` ago, to now. Their count over the span is the sweep's recent rate.
  struct Recent {
    std::int64_t trials = 0;
    double span_s = 0.0;
  };
  Recent finished_since(const std::string& sweep_id, double seconds);

  // The next trial of the sweep to run, the dearest first (TrialSpec::cost, then the sweep's
  // order): a pending one, or a running one
  // whose lease is dead (its process gone on this host, or no heartbeat for `lease_s`). Marks it
  // running for `worker`.
  std::optional<ClaimedTrial> claim(const std::string& sweep_id, const WorkerId& worker,
                                    double lease_s);
  // Renews the lease; false when the trial is no longer this worker's (taken over).
  bool heartbeat(const std::string& key, const WorkerId& worker);
  void save_checkpoint(const std::string& key, const WorkerId& worker, const std::string& bytes);
  // Stores the outcome (done: result, curve and model in one transaction; failed: the reason).
  // False, storing nothing, when the trial is no longer this worker's running trial (its lease
  // expired and another worker took it over, or it was finished meanwhile): the result of a
  // worker that lost its lease is not counted twice.
  [[nodiscard]] bool finish(const std::string& key, const WorkerId& worker,
                            const TrialOutcome& outcome, double seconds);
  // Back to pending (an interrupted trial), keeping its checkpoint.
  void release(const std::string& key, const WorkerId& worker);

  std::vector<TrialRecord> trials(const std::string& sweep_id);
  // The stored model of a done trial, by key or unique prefix. Error otherwise.
  std::string model(const std::string& key_or_prefix, std::string* full_key = nullptr);

 private:
  schema::Database& db_;
};

}  // namespace anemone::sweeps
