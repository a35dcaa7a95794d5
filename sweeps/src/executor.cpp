#include "anemone/sweeps/executor.hpp"

#include <algorithm>
#include <cmath>
#include <exception>

#include "anemone/schema/database.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::sweeps {
namespace {

namespace an = anemone::analysis;
using Clock = std::chrono::steady_clock;

}  // namespace

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

double eta_seconds(std::int64_t remaining, double trials_per_hour) {
  if (!(trials_per_hour > 0)) return std::nan("");
  return static_cast<double>(remaining) / trials_per_hour * 3600.0;
}

Progress make_progress(const TrialCounts& counts, std::int64_t finished, double elapsed_s) {
  Progress p;
  p.counts = counts;
  p.elapsed_s = elapsed_s;
  p.trials_per_hour =
      finished > 0 && elapsed_s > 0 ? static_cast<double>(finished) / elapsed_s * 3600.0 : 0.0;
  p.eta_s = eta_seconds(counts.pending + counts.running, p.trials_per_hour);
  return p;
}

std::optional<an::ModelFile> resume_checkpoint(const std::string& bytes, const std::string& key,
                                               const LogFn& log) {
  std::string damaged;
  std::optional<an::ModelFile> resume = decode_checkpoint(bytes, key, &damaged);
  if (!damaged.empty() && log) log("warning: " + damaged);
  return resume;
}

ExecutedTrial execute_trial(const TrialSpec& trial, const an::ModelFile* resume,
                            const an::ModelFile* init, const TrialInputs& inputs,
                            const TrialTransport& transport) {
  const auto start = Clock::now();
  auto last_checkpoint = start;
  TrialCallbacks callbacks;
  callbacks.on_epoch = [&](const an::EpochReport&,
                           const std::function<an::ModelFile()>& checkpoint) {
    if (transport.between_epochs && !transport.between_epochs()) return false;
    const bool stop = transport.stop && transport.stop();
    const auto now = Clock::now();
    if (stop ||
        std::chrono::duration<double>(now - last_checkpoint).count() > inputs.checkpoint_every_s) {
      last_checkpoint = now;
      const an::ModelFile ck = checkpoint();
      // A trainer that has not taken a step yet has nothing worth resuming from.
      if (ck.state.started() && transport.save_checkpoint)
        transport.save_checkpoint(an::model_file_bytes(ck), stop);
    }
    return !stop;
  };
  ExecutedTrial executed;
  executed.outcome = run_trial(trial, inputs.spec, inputs.data, inputs.hashes, callbacks, resume,
                               &inputs.baselines, init);
  executed.seconds = seconds_since(start);
  return executed;
}

std::string trial_log_line(const TrialSpec& trial, const TrialOutcome& outcome, double seconds,
                           const std::string& where) {
  return std::string(outcome.done ? "done " : "FAILED ") + trial.key.substr(0, 12) +
         " (configuration " + std::to_string(trial.configuration + 1) + ", " + trial.fold.label +
         ", seed " + std::to_string(trial.seed) + ") in " + format_fixed(seconds, 1) + " s" +
         where + (outcome.done ? "" : ": " + outcome.reason);
}

bool settle_trial(TrialStore& store, const TrialSpec& trial, const WorkerId& worker,
                  const TrialOutcome& outcome, double seconds, const LogFn& log,
                  const std::string& where) {
  if (outcome.interrupted) {
    store.release(trial.key, worker);
    return false;
  }
  if (!store.finish(trial.key, worker, outcome, seconds)) {
    if (log) log(lost_lease_warning(trial.key, where));
    return false;
  }
  if (log) log(trial_log_line(trial, outcome, seconds, where));
  return true;
}

bool run_claimed_trial(TrialStore& store, const WorkerId& worker, const ClaimedTrial& claimed,
                       const TrialSpec& trial,
                       const std::map<std::string, std::string>& init_models,
                       const TrialInputs& inputs, LeaseHeartbeat* heartbeat,
                       TrialTransport transport, const std::string& where) {
  const std::optional<an::ModelFile> resume =
      resume_checkpoint(claimed.checkpoint, trial.key, inputs.log);
  std::optional<an::ModelFile> init;
  if (!trial.init_trial.empty()) {
    init = an::model_file_from_bytes(init_models.at(trial.init_trial),
                                     "model of trial " + trial.init_trial.substr(0, 12));
  }
  transport.save_checkpoint = [&](std::string bytes, bool /*stopping*/) {
    store.save_checkpoint(trial.key, worker, bytes);
  };
  ExecutedTrial executed;
  {
    const HeldLease lease(heartbeat, trial.key, worker);
    auto between = std::move(transport.between_epochs);
    transport.between_epochs = [&] {
      if (between && !between()) return false;
      return !lease.lost();  // taken over: stop quietly
    };
    executed = execute_trial(trial, resume ? &*resume : nullptr, init ? &*init : nullptr, inputs,
                             transport);
  }
  return settle_trial(store, trial, worker, executed.outcome, executed.seconds, inputs.log, where);
}

// ---- LeaseHeartbeat ----

std::chrono::milliseconds heartbeat_interval(double lease_s) {
  const double ms = std::clamp(lease_s * 1000.0 / 3.0, 10.0, 5000.0);
  return std::chrono::milliseconds(static_cast<std::int64_t>(ms));
}

LeaseHeartbeat::LeaseHeartbeat(const std::filesystem::path& db_path, std::string sweep_id,
                               std::chrono::milliseconds interval)
    : sweep_id_(std::move(sweep_id)), interval_(interval) {
  thread_ = std::thread([this, db_path] { run(db_path); });
}

LeaseHeartbeat::~LeaseHeartbeat() {
  {
    std::lock_guard lock(mutex_);
    quit_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void LeaseHeartbeat::hold(const std::string& key, const WorkerId& worker) {
  std::lock_guard lock(mutex_);
  held_[key] = Held{worker, ++generation_};
  lost_.erase(key);
}

void LeaseHeartbeat::drop(const std::string& key) {
  std::lock_guard lock(mutex_);
  held_.erase(key);
  lost_.erase(key);
}

bool LeaseHeartbeat::lost(const std::string& key) const {
  std::lock_guard lock(mutex_);
  return lost_.contains(key);
}

bool LeaseHeartbeat::cancelled() const {
  std::lock_guard lock(mutex_);
  return cancelled_;
}

std::int64_t LeaseHeartbeat::renewals() const {
  std::lock_guard lock(mutex_);
  return renewals_;
}

void LeaseHeartbeat::run(const std::filesystem::path& db_path) {
  std::optional<schema::Database> db;
  std::unique_lock lock(mutex_);
  while (!wake_.wait_for(lock, interval_, [&] { return quit_; })) {
    const std::map<std::string, Held> held = held_;
    lock.unlock();
    // The database is written outside the lock: hold() and drop() never wait for SQLite.
    std::set<std::string> renewed, gone;
    bool cancel_seen = false;
    try {
      if (!db) db.emplace(schema::Database::open(db_path));
      TrialStore store(*db);
      for (const auto& [key, h] : held) {
        (store.heartbeat(key, h.worker) ? renewed : gone).insert(key);
      }
      cancel_seen = store.sweep_state(sweep_id_) == SweepState::Cancelled;
    } catch (const std::exception&) {
      // Busy beyond the timeout, or the database unreachable for now: the next beat retries
      // (a lease is several beats long).
    }
    lock.lock();
    renewals_ += static_cast<std::int64_t>(renewed.size());
    cancelled_ = cancelled_ || cancel_seen;
    // A trial dropped or held anew meanwhile is not marked lost by a renewal made before.
    for (const auto& key : gone) {
      const auto it = held_.find(key);
      if (it != held_.end() && it->second.generation == held.at(key).generation) lost_.insert(key);
    }
  }
}

}  // namespace anemone::sweeps
