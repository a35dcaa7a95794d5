#pragma once
// The trial executor: the one per-trial sequence that every runner shares, whatever carries its
// trials. The worker threads of run_sweep (runner.hpp), rank 0's own trial and every other rank
// of an MPI job (mpi_runner.hpp) differ only in transport: how a trial arrives, where its
// checkpoints go and where its outcome is stored.
//
//   resume_checkpoint()  a claimed trial's checkpoint decoded; a damaged one is logged ("warning:
//                        trial KEY: its checkpoint is damaged ...") and the trial starts afresh
//   execute_trial()      run_trial() with the checkpoint cadence: every `checkpoint_every_s`,
//                        and once more when the transport says stop
//   settle_trial()       the outcome into the trial store (an interrupted trial back to pending),
//                        with the log line or the lost-lease warning
//   run_claimed_trial()  the three above for a process that holds the store (the threads, rank 0)
//   LeaseHeartbeat       renews the leases of every trial the process holds, on its own thread
//   make_progress()      the sweep's rate and ETA: the one formula of `sweep run` and `status`
//
// The executor includes no MPI header (the library builds without MPI).

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include "anemone/analysis/model_file.hpp"
#include "anemone/sweeps/spec.hpp"
#include "anemone/sweeps/store.hpp"
#include "anemone/sweeps/trial.hpp"

namespace anemone::sweeps {

using LogFn = std::function<void(const std::string&)>;

// ---- Progress ----

// Seconds since `start` on the monotonic clock (run times, trial times, waits).
double seconds_since(std::chrono::steady_clock::time_point start);

struct Progress {
  TrialCounts counts;
  double elapsed_s = 0.0;
  double trials_per_hour = 0.0;  // trials finished by this run per hour (0 until one is)
  double eta_s = 0.0;            // NaN while unknown
};

// The time left for `remaining` trials at `trials_per_hour`: NaN while the rate is unknown (0).
double eta_seconds(std::int64_t remaining, double trials_per_hour);

// A run's progress: `finished` trials (done or failed) by this run in `elapsed_s`, the rest
// (pending and running in `counts`) at that rate.
Progress make_progress(const TrialCounts& counts, std::int64_t finished, double elapsed_s);

// ---- One trial ----

// What every trial of a sweep reads. The referenced objects outlive every trial run with them;
// several threads may run trials with one TrialInputs at once (`baselines` is thread-safe, `log`
// must be).
struct TrialInputs {
  const SweepSpec& spec;
  const std::map<std::string, analysis::SequenceSet>& data;  // mission -> sequences
  const std::map<std::string, std::string>& hashes;          // mission -> dataset hash
  BaselineCache& baselines;
  double checkpoint_every_s = 120.0;
  LogFn log;  // may be empty
};

// The transport's side of a running trial. Every hook is called on the trial's thread, between
// epochs; an empty hook does nothing.
struct TrialTransport {
  // First, after every epoch: the transport's own work (rank 0 serves the other ranks here).
  // False: the trial is no longer this worker's (its lease was taken over): it stops at once,
  // without a checkpoint.
  std::function<bool()> between_epochs;
  // True: save a checkpoint and stop the trial (a signal, a cancelled sweep, rank 0's Stop).
  std::function<bool()> stop;
  // A started trainer state (a model file's bytes) to keep; `stopping`: the last one before
  // the trial stops.
  std::function<void(std::string bytes, bool stopping)> save_checkpoint;
};

struct ExecutedTrial {
  TrialOutcome outcome;  // outcome.interrupted: stopped by the transport, nothing to store
  double seconds = 0.0;  // wall time of run_trial
};

// The checkpoint of a claimed trial to resume from: nothing when `bytes` is empty, or when they
// are damaged, which is then logged (a warning) so that it is never dropped silently.
std::optional<analysis::ModelFile> resume_checkpoint(const std::string& bytes,
                                                     const std::string& key, const LogFn& log);

// Runs `trial` (run_trial) from `resume` when given, else warm-started from `init` (required
// when trial.init_trial is set), saving its trainer state through the transport every
// inputs.checkpoint_every_s and when the transport says stop.
ExecutedTrial execute_trial(const TrialSpec& trial, const analysis::ModelFile* resume,
                            const analysis::ModelFile* init, const TrialInputs& inputs,
                            const TrialTransport& transport);

// The log line of a finished trial: "done KEY12 (configuration N, FOLD, seed S) in T s" (or
// "FAILED ...: reason"), `where` appended after the time ("" or " on rank N").
std::string trial_log_line(const TrialSpec& trial, const TrialOutcome& outcome, double seconds,
                           const std::string& where = "");

// Stores what `trial` came to under `worker`'s lease: an interrupted trial goes back to pending
// (its checkpoint kept); a finished one's outcome is stored and logged. True when an outcome was
// stored. False for an interrupted trial, and for one whose lease passed to another worker
// meanwhile (nothing stored; lost_lease_warning() logged).
bool settle_trial(TrialStore& store, const TrialSpec& trial, const WorkerId& worker,
                  const TrialOutcome& outcome, double seconds, const LogFn& log,
                  const std::string& where = "");

class LeaseHeartbeat;

// A claimed trial run here from start to store, in a process that holds the trial store (the
// worker threads, rank 0's own trial): resume_checkpoint(), the warm start from
// `init_models` (parent trial key -> model file bytes), execute_trial() with checkpoints saved
// into `store`, and settle_trial(). `heartbeat` (may be null) holds the lease while it runs: a
// lease it finds taken over stops the trial quietly. True when an outcome was stored.
bool run_claimed_trial(TrialStore& store, const WorkerId& worker, const ClaimedTrial& claimed,
                       const TrialSpec& trial,
                       const std::map<std::string, std::string>& init_models,
                       const TrialInputs& inputs, LeaseHeartbeat* heartbeat,
                       TrialTransport transport, const std::string& where = "");

// ---- Leases ----

// How often a lease of `lease_s` seconds is renewed: every 5 s, or three times per lease when
// it is shorter than 15 s.
std::chrono::milliseconds heartbeat_interval(double lease_s);

// Renews the lease of every trial this process holds, every `interval`, on its own thread and
// its own connection to the database at `db_path`, so that a lease never depends on training
// progress: an epoch, a linear start or an evaluation longer than the lease keeps its trial. It
// also reads the sweep's state, so that a cancelled sweep is noticed within one interval.
//
// Threading: hold(), drop(), lost() and cancelled() may be called from any thread. The heartbeat
// makes no other call than on its own connection (under MPI: no MPI call). A renewal that fails
// (the database busy beyond its timeout) is retried at the next interval.
class LeaseHeartbeat {
 public:
  LeaseHeartbeat(const std::filesystem::path& db_path, std::string sweep_id,
                 std::chrono::milliseconds interval);
  ~LeaseHeartbeat();  // stops the thread and waits for it
  LeaseHeartbeat(const LeaseHeartbeat&) = delete;
  LeaseHeartbeat& operator=(const LeaseHeartbeat&) = delete;

  // Renews `key`'s lease for `worker` from now on (its claim has just renewed it).
  void hold(const std::string& key, const WorkerId& worker);
  // No longer renews `key` (its outcome is being stored or it went back).
  void drop(const std::string& key);
  // True when a renewal of `key` found it no longer held by its worker (taken over).
  bool lost(const std::string& key) const;
  bool cancelled() const;
  // Renewals so far (for tests: every held lease renewed counts one).
  std::int64_t renewals() const;

 private:
  void run(const std::filesystem::path& db_path);

  const std::string sweep_id_;
  const std::chrono::milliseconds interval_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool quit_ = false;
  bool cancelled_ = false;
  std::int64_t renewals_ = 0;
  struct Held {
    WorkerId worker;
    std::uint64_t generation = 0;  // which hold(): a renewal of an earlier one marks nothing
  };
  std::uint64_t generation_ = 0;
  std::map<std::string, Held> held_;
  std::set<std::string> lost_;
  std::thread thread_;
};

// Holds a trial's lease for as long as it lives (nothing with a null heartbeat).
class HeldLease {
 public:
  HeldLease(LeaseHeartbeat* heartbeat, const std::string& key, const WorkerId& worker)
      : heartbeat_(heartbeat), key_(key) {
    if (heartbeat_) heartbeat_->hold(key_, worker);
  }
  ~HeldLease() {
    if (heartbeat_) heartbeat_->drop(key_);
  }
  HeldLease(const HeldLease&) = delete;
  HeldLease& operator=(const HeldLease&) = delete;
  bool lost() const { return heartbeat_ && heartbeat_->lost(key_); }

 private:
  LeaseHeartbeat* heartbeat_;
  std::string key_;
};

}  // namespace anemone::sweeps
