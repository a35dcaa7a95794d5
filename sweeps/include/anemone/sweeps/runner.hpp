#pragma once
// Running a sweep on one machine: prepare (import missing missions, synchronize every mission
// once, make the folds and the trials, record them all as pending), then run the trials on
// worker threads, each with its own database connection, until every trial has ended (trials
// another process runs are waited for, and taken over if it dies). Each thread runs its trials
// through the trial executor (executor.hpp); one LeaseHeartbeat renews every thread's lease.
//
// Resume: a killed sweep continues where it stopped (store.hpp: leases of dead processes are
// taken over at once, others after `lease_s`); finished trials never run again; a long trial
// saves its trainer state every `checkpoint_every_s` and continues from it, with the same result
// as without the interruption. A failed trial never stops the sweep.

#include <atomic>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "anemone/schema/database.hpp"
#include "anemone/sweeps/executor.hpp"
#include "anemone/sweeps/folds.hpp"
#include "anemone/sweeps/spec.hpp"
#include "anemone/sweeps/store.hpp"
#include "anemone/sweeps/trial.hpp"

namespace anemone::sweeps {

struct PreparedSweep {
  SweepSpec spec;
  std::map<std::string, analysis::SequenceSet> data;  // mission -> sequences
  std::map<std::string, std::string> hashes;          // mission -> dataset hash
  std::vector<Fold> folds;
  std::vector<TrialSpec> trials;
  SweepRecord record;  // id: the hash of the canonical spec and the dataset hashes
  // A retrain sweep's warm starts: parent trial key -> its model file's bytes.
  std::map<std::string, std::string> init_models;
};

// Imports the [[data.import]] missions the database lacks, synchronizes every mission (datasets
// stored by content hash) and plans the trials (a [retrain] spec: with the parent's models to
// start from, read from the database). Writes nothing about the sweep itself.
PreparedSweep prepare_sweep(schema::Database& db, const SweepSpec& spec,
                            const std::function<void(const std::string&)>& log = {});

struct RunOptions {
  int workers = 1;
  double lease_s = 60.0;  // heartbeats come every 5 s, or three times per lease when shorter
  double checkpoint_every_s = 120.0;  // a long trial's trainer state, saved this often
  // Called about twice a second on the calling thread, and once at the end.
  std::function<void(const Progress&)> progress;
  std::function<void(const std::string&)> log;  // one line per finished or failed trial
  // Set by the caller to stop: running trials save a checkpoint and go back to pending.
  const std::atomic<bool>* stop = nullptr;
};

// Records the sweep and its trials (every trial pending before the first trains), then runs
// them. Returns the sweep's counts when no trial is left to run, or when stopped or cancelled.
TrialCounts run_sweep(const std::filesystem::path& db_path, const PreparedSweep& sweep,
                      const RunOptions& options);

}  // namespace anemone::sweeps
