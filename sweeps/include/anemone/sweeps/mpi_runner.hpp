#pragma once
// Running a sweep on the ranks of an MPI job: `mpirun -n N anemone sweep run SPEC --mpi` (or
// `srun` under Slurm), through Boost.MPI over Open MPI. This header includes no MPI header;
// MPI is initialized only by constructing an MpiSession, which only `sweep run --mpi` does.
//
// Roles. Rank 0 alone opens the database: it prepares the sweep (imports, synchronizes, plans,
// records every trial as pending), hands out trials on demand, writes every result, periodic
// checkpoint and model into the trial store, and alone prints. The other ranks (workers) never
// touch the database or the spec's files: they receive the spec's text once, each mission's
// synchronized data the first time a trial of theirs needs it (so a fold's data crosses the
// network once per rank, not once per trial), and each trial with its checkpoint; they send back
// the outcome (result, learning curve, model file), and the trainer state every
// `checkpoint_every_s`. Rank 0 trains too whenever no worker is waiting for work: between its
// own epochs (the trainer's epoch callback) it serves the workers' messages. A worker holds two
// trials at a time (the one it trains and the next, both `running` in the store), so it starts
// the next one the moment it finishes one instead of waiting for rank 0's next epoch; every
// message after the start is posted (MPI_Isend), so no rank waits for another to take it
// (bench/RESULTS.md measures what is left of the cost).
//
// Every rank runs its trials through the trial executor (executor.hpp), as the threads of
// run_sweep do; only the transport differs.
//
// Leases: every trial is claimed under rank 0's process (host:pid of rank 0, `thread` = the rank
// that trains it); rank 0's LeaseHeartbeat (executor.hpp) renews all of them on its own thread,
// however long rank 0's own epochs take. The results do not depend on the
// number of ranks: a trial is computed with one thread from the same data whatever rank runs it.
//
// Failures. A failed trial is stored as failed and the sweep goes on. Ranks whose kernel build
// (or numerics version) differs from rank 0's are refused at start with an error naming both.
// A rank that crashes ends the job (mpirun notices the dead process and kills the others); its
// trials stay `running` under rank 0's dead process, and running the same command again resumes
// from the database at once on the same host (after `lease_s` from another host), each trial from
// its last checkpoint. SIGINT/SIGTERM to every rank (mpirun forwards them; under Slurm
// `scancel --signal=TERM`, not a signal to srun, which cancels the step): running trials
// checkpoint and go back to pending, as without MPI.
//
// Threading: one thread per rank makes every MPI call (MPI_THREAD_FUNNELED: rank 0's lease
// heartbeat runs on a second thread, which makes none).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <vector>

#include "anemone/schema/database.hpp"
#include "anemone/sweeps/runner.hpp"

namespace anemone::sweeps {

// This process's MPI environment: MPI_Init on construction, MPI_Finalize on destruction (never
// MPI_Abort: an error travels as an exception and the other ranks are told to stop first).
class MpiSession {
 public:
  MpiSession();
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  int rank() const;
  int size() const;

  struct Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// Messages and bytes, counted by rank 0. Every message of the job goes to or from rank 0 (the
// workers never talk to each other); one message is one Boost.MPI packed archive, which Boost
// sends as one MPI message (MPI_Mprobe/MPI_Mrecv, MPI 3).
struct MpiTraffic {
  std::int64_t messages_sent = 0;
  std::int64_t bytes_sent = 0;
  std::int64_t messages_received = 0;
  std::int64_t bytes_received = 0;
};

struct MpiRunSummary {
  TrialCounts counts;  // the whole sweep's, at the end
  int ranks = 0;
  std::int64_t finished = 0;  // trials this job finished (done or failed)
  std::int64_t finished_by_root = 0;
  std::vector<std::int64_t> finished_by_rank;  // [rank]: trials each rank finished
  MpiTraffic traffic;
  // The workers' time with no trial to train (summed, and the longest stretch): what rank 0
  // answering between its own epochs costs them. Includes the wait for the first trials and
  // their data; excludes the final wait for the end of the job.
  double worker_wait_s = 0.0;
  double max_worker_wait_s = 0.0;
  // Rank 0's time (seconds) writing the workers' results and checkpoints into the store,
  // receiving and unpacking their messages, and idle (nothing of its own to train).
  double root_store_s = 0.0;
  double root_receive_s = 0.0;
  double root_idle_s = 0.0;
};

// Rank 0. Checks every rank's kernel build first, then `prepare`s the sweep on the database at
// `db_path` (opened here, by rank 0 only), records it and runs it over every rank. `options`
// as for run_sweep (`workers` ignored: one trial per rank at a time; `stop` is honoured; progress
// and log are called on this thread). Error: the ranks' builds differ (naming both), `prepare`
// failed, or a worker reported an error; the workers are released before it is thrown.
MpiRunSummary run_sweep_mpi_root(MpiSession& mpi, const std::filesystem::path& db_path,
                                 const std::function<PreparedSweep(schema::Database&)>& prepare,
                                 const RunOptions& options);

// Every other rank: serves rank 0 until it says the job is over, printing nothing. `stop` (a
// signal arrived) is polled between epochs: the running trial checkpoints and goes back to rank 0.
void run_sweep_mpi_worker(MpiSession& mpi, const std::function<bool()>& stop);

}  // namespace anemone::sweeps
