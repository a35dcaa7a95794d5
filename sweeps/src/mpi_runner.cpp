// The MPI scheduler (mpi_runner.hpp): the only file of anemone that includes MPI headers.
//
// Protocol (every message a Boost.MPI packed archive of one struct below, one tag per kind):
//   worker -> 0   Hello       once: host, pid, kernel build, numerics version
//   0 -> worker   Setup       once: the spec's text, or why this rank is refused
//   worker -> 0   Report      "ready" (empty key) at first, then one per Assignment: its
//                             outcome, or "interrupted" (with a checkpoint when it had started)
//   0 -> worker   Assignment  a trial (with its checkpoint and the missions this rank lacks), or
//                             the end of the job; rank 0 keeps kTrialsPerWorker trials assigned
//                             to each worker (the one it trains, the next queued), topping it up
//                             on each Report
//   worker -> 0   Checkpoint  a running trial's trainer state, every checkpoint_every_s
//   0 -> worker   Stop        stop: the running trial checkpoints, the queued ones go back
//   worker -> 0   Fatal       an error outside any trial: rank 0 stops the job and reports it
// Waiting ranks poll (MPI_Iprobe and a short sleep) rather than block: Open MPI's blocking
// receive spins on a core that a trainer could use. For the same reason every message after the
// start is posted (MPI_Isend, Channel::post): a blocking send of more than the eager limit spins
// until the receiver takes it, and rank 0 takes messages only between its epochs.
#include <unistd.h>

#include <algorithm>
#include <boost/mpi/communicator.hpp>
#include <boost/mpi/environment.hpp>
#include <boost/mpi/packed_iarchive.hpp>
#include <boost/mpi/packed_oarchive.hpp>
#include <boost/optional.hpp>
#include <boost/serialization/array_wrapper.hpp>
#include <boost/serialization/map.hpp>
#include <boost/serialization/string.hpp>
#include <boost/serialization/vector.hpp>
#include <chrono>
#include <cmath>
#include <deque>
#include <memory>
#include <optional>
#include <set>
#include <thread>
#include <vector>

#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/sweeps/mpi_runner.hpp"

namespace boost::serialization {

template <class Archive>
void serialize(Archive& ar, anemone::analysis::Matrix& m, unsigned /*version*/) {
  Eigen::Index rows = m.rows(), cols = m.cols();
  ar& rows& cols;
  if (Archive::is_loading::value) m.resize(rows, cols);
  ar& make_array(m.data(), static_cast<std::size_t>(rows * cols));
}

template <class Archive>
void serialize(Archive& ar, anemone::analysis::ChannelInfo& c, unsigned /*version*/) {
  ar& c.name& c.unit& c.is_angle;
}

template <class Archive>
void serialize(Archive& ar, anemone::analysis::SequenceSet& s, unsigned /*version*/) {
  ar& s.rate_hz& s.input_channels& s.output_channels& s.inputs& s.outputs& s.start_s& s.mission;
}

}  // namespace boost::serialization

namespace anemone::sweeps {
namespace {

namespace an = anemone::analysis;
namespace mpi = boost::mpi;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

enum Tag : int { kHello = 1, kSetup, kReport, kAssignment, kCheckpoint, kStop, kFatal };

struct Hello {
  std::string host;
  std::int64_t pid = 0;
  std::string kernels;
  int numerics = 0;
  template <class A>
  void serialize(A& ar, unsigned) {
    ar& host& pid& kernels& numerics;
  }
};

struct Setup {
  std::string refusal;  // non-empty: this rank may not take part; the job ends
  std::string spec_text;
  std::string spec_path;
  std::map<std::string, std::string> hashes;
  double checkpoint_every_s = 120.0;
  template <class A>
  void serialize(A& ar, unsigned) {
    ar& refusal& spec_text& spec_path& hashes& checkpoint_every_s;
  }
};

struct Assignment {
  bool end = false;                                // no trial: the job is over
  std::string trial;                               // TrialSpec as JSON
  std::string checkpoint;                          // a model file to resume from, or empty
  std::map<std::string, an::SequenceSet> data;     // the trial's missions this rank lacks
  std::map<std::string, std::string> init_models;  // retrain: the model to start from, once
  std::map<std::string, std::string> baselines;    // fold key -> its fitted baselines, once
  template <class A>
  void serialize(A& ar, unsigned) {
    ar& end& trial& checkpoint& data& init_models& baselines;
  }
};

struct Report {
  std::string key;  // empty: ready, no trial to report
  bool done = false;
  bool interrupted = false;  // stopped: `checkpoint` holds its state, back to pending
  bool leaving = false;      // this rank stops (a signal): give it no more trials
  std::string reason, result, curve, model, checkpoint;
  double seconds = 0.0;
  // How long this rank waited for its previous trial after asking for it (what serving from
  // rank 0's epoch callback costs a worker).
  double waited_s = 0.0;
  // Baselines this rank fitted (fold key -> fit) that rank 0 did not send: every rank fits a
  // fold's baselines once for all of them, as the threads of one process share their cache.
  std::map<std::string, std::string> baselines;
  template <class A>
  void serialize(A& ar, unsigned) {
    ar& key& done& interrupted& leaving& reason& result& curve& model& checkpoint& seconds&
        waited_s& baselines;
  }
};

struct CheckpointMessage {
  std::string key, bytes;
  template <class A>
  void serialize(A& ar, unsigned) {
    ar& key& bytes;
  }
};

struct Fatal {
  std::string message;
  template <class A>
  void serialize(A& ar, unsigned) {
    ar& message;
  }
};

struct Empty {
  template <class A>
  void serialize(A&, unsigned) {}
};

// ---- TrialSpec over the wire (JSON: it is a few hundred bytes, read once per trial) ----

std::string trial_to_text(const TrialSpec& t) {
  return nlohmann::json{{"key", t.key},
                        {"configuration", t.configuration},
                        {"given", t.given},
                        {"resolved", t.resolved},
                        {"fold", t.fold.to_json()},
                        {"seed", t.seed},
                        {"train_command", t.train_command},
                        {"init_trial", t.init_trial},
                        {"cost", t.cost}}
      .dump();
}

TrialSpec trial_from_text(const std::string& text) {
  const auto j = nlohmann::json::parse(text);
  TrialSpec t;
  t.key = j.at("key");
  t.configuration = j.at("configuration");
  t.given = j.at("given").get<an::TrainOptionValues>();
  t.resolved = j.at("resolved").get<an::TrainOptionValues>();
  t.fold = Fold::from_json(j.at("fold"));
  t.seed = j.at("seed");
  t.train_command = j.at("train_command");
  t.cost = j.at("cost");
  t.init_trial = j.at("init_trial");
  return t;
}

// ---- Sending and receiving, counted ----

// A rank that has work never waits for another one to take a message: everything but the start
// (Hello, Setup) is posted (MPI_Isend) and completes while the sender goes on; the archive lives
// in the outbox until then. A blocking send of a model-sized message (above Open MPI's eager
// limit, 4 kB in shared memory) waits until the receiver matches it: a worker reporting a trial
// used to spin in MPI_Send until rank 0's next epoch.
class Channel {
 public:
  explicit Channel(const mpi::communicator& world) : world_(world) {}

  template <class T>
  void send(int dest, Tag tag, const T& message) {
    mpi::packed_oarchive oa(world_);
    oa << message;
    world_.send(dest, tag, oa);
    count_sent(oa.size());
  }

  template <class T>
  void post(int dest, Tag tag, const T& message) {
    auto oa = std::make_unique<mpi::packed_oarchive>(world_);
    *oa << message;
    count_sent(oa->size());
    mpi::request request = world_.isend(dest, tag, *oa);
    outbox_.push_back({std::move(oa), request});
  }

  // Completes what it can of the posted messages; true when none is left.
  bool flush() {
    std::erase_if(outbox_, [](Posted& p) { return !p.request.active() || p.request.test(); });
    return outbox_.empty();
  }

  // Waits (without spinning) until every posted message is taken, for at most `limit`; what is
  // left then is cancelled (its receiver has ended the job).
  void drain(std::chrono::milliseconds limit) {
    const auto deadline = Clock::now() + limit;
    auto pause = std::chrono::microseconds(20);
    while (!flush() && Clock::now() < deadline) {
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(2000));
    }
    // A cancelled request still has to complete (MPI_Cancel, then MPI_Test) before its buffer
    // may be freed. One that has not completed within a short while keeps its buffer until the
    // process ends, rather than being freed under a send still in flight.
    for (auto& p : outbox_) p.request.cancel();
    const auto until = Clock::now() + std::chrono::milliseconds(200);
    for (auto& p : outbox_) {
      while (p.request.active() && !p.request.test() && Clock::now() < until)
        std::this_thread::sleep_for(std::chrono::microseconds(50));
      // Left to the end of the process on purpose: MPI may still read it.
      if (p.request.active() && !p.request.test()) static_cast<void>(p.archive.release());
    }
    outbox_.clear();
  }

  template <class T>
  T receive(int source, int tag) {
    const auto start = Clock::now();
    mpi::packed_iarchive ia(world_);
    world_.recv(source, tag, ia);
    ++traffic_.messages_received;
    traffic_.bytes_received += static_cast<std::int64_t>(ia.size());
    T message;
    ia >> message;
    receive_s_ += since(start);
    return message;
  }

  boost::optional<mpi::status> poll(int source = mpi::any_source, int tag = mpi::any_tag) {
    return world_.iprobe(source, tag);
  }

  // Waits for a message from `source` with `tag` without spinning a core: probes (completing
  // posted messages meanwhile), then sleeps a little longer each time up to 2 ms (a reply to a
  // worker usually comes within microseconds).
  mpi::status wait(int source, int tag) {
    auto pause = std::chrono::microseconds(20);
    for (;;) {
      if (auto st = world_.iprobe(source, tag)) return *st;
      flush();
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(2000));
    }
  }

  const MpiTraffic& traffic() const { return traffic_; }
  double receive_s() const { return receive_s_; }  // in receive(): unpacking included

 private:
  struct Posted {
    std::unique_ptr<mpi::packed_oarchive> archive;  // what `request` sends
    mpi::request request;
  };
  void count_sent(std::size_t bytes) {
    ++traffic_.messages_sent;
    traffic_.bytes_sent += static_cast<std::int64_t>(bytes);
  }
  const mpi::communicator& world_;
  MpiTraffic traffic_;
  std::vector<Posted> outbox_;
  double receive_s_ = 0.0;
};

std::string hostname() { return WorkerId::self(0).host; }

}  // namespace

struct MpiSession::Impl {
  // Never MPI_Abort on an exception: the ranks are released in order and the error is printed.
  mpi::environment env{mpi::threading::single, /*abort_on_exception=*/false};
  mpi::communicator world;
};

MpiSession::MpiSession() : impl_(std::make_unique<Impl>()) {}
MpiSession::~MpiSession() = default;
int MpiSession::rank() const { return impl_->world.rank(); }
int MpiSession::size() const { return impl_->world.size(); }

// ---- Rank 0 ----

namespace {

// How many trials a worker holds at once: the one it trains and the next, so that it starts the
// next one the moment it reports the last (rank 0 answers only between its own epochs, and not
// during its own trial's linear start, evaluation and database writes).
constexpr std::size_t kTrialsPerWorker = 2;

class Root {
 public:
  Root(MpiSession& mpi, const RunOptions& options)
      : world_(mpi.impl().world), channel_(world_), options_(options), self_(WorkerId::self(0)) {}

  MpiRunSummary run(const std::filesystem::path& db_path,
                    const std::function<PreparedSweep(schema::Database&)>& prepare) {
    const int n = world_.size();
    // Every rank says who it is before anything is prepared: a rank of another build is refused
    // before the database is touched.
    std::vector<Hello> hellos(static_cast<std::size_t>(n));
    for (int i = 1; i < n; ++i) {
      const mpi::status st = channel_.wait(mpi::any_source, kHello);
      hellos[static_cast<std::size_t>(st.source())] = channel_.receive<Hello>(st.source(), kHello);
    }
    const std::string kernels(an::kernel_build());
    std::string refusal;
    for (int i = 1; i < n && refusal.empty(); ++i) {
      const Hello& h = hellos[static_cast<std::size_t>(i)];
      const std::string who =
          "rank " + std::to_string(i) + " (" + h.host + ", pid " + std::to_string(h.pid) + ")";
      if (h.kernels != kernels) {
        // NOLINTBEGIN(performance-inefficient-string-concatenation): built once, the loop ends
        refusal = who + " runs the " + h.kernels + " kernel build and rank 0 (" + hostname() +
                  ") runs the " + kernels +
                  " build, which round differently: every rank of a sweep must run the same "
                  "build (nodes of one CPU type, or ANEMONE_SIMD=generic on every rank)";
        // NOLINTEND(performance-inefficient-string-concatenation)
      } else if (h.numerics != kNumericsVersion) {
        refusal = who + " runs numerics version " + std::to_string(h.numerics) +
                  " and rank 0 version " + std::to_string(kNumericsVersion) +
                  ": every rank must run the same anemone";
      }
    }
    if (!refusal.empty()) release_all(refusal);

    std::optional<schema::Database> db;
    try {
      db.emplace(schema::Database::open(db_path));
      sweep_ = std::make_unique<PreparedSweep>(prepare(*db));
      store_ = std::make_unique<TrialStore>(*db);
      store_->register_sweep(sweep_->record, sweep_->trials);
    } catch (const std::exception& e) {
      release_all(std::string("rank 0 could not start the sweep: ") + e.what(), false);
      throw;
    }
    for (const auto& t : sweep_->trials) by_key_[t.key] = &t;
    Setup setup;
    setup.spec_text = sweep_->spec.text;
    setup.spec_path = sweep_->spec.path.string();
    setup.hashes = sweep_->hashes;
    setup.checkpoint_every_s = options_.checkpoint_every_s;
    for (int i = 1; i < n; ++i) channel_.send(i, kSetup, setup);
    workers_.resize(static_cast<std::size_t>(n));
    finished_by_rank_.assign(static_cast<std::size_t>(n), 0);
    start_ = Clock::now();
    last_beat_ = start_;

    try {
      loop();
    } catch (...) {
      // Whatever went wrong here, the workers are told the job is over before it is reported.
      stop_workers();
      end_all();
      throw;
    }
    stop_workers();
    end_all();
    report_progress(true);
    if (!fatal_.empty()) throw Error("sweep " + sweep_->record.id + ": " + fatal_);
    MpiRunSummary summary;
    summary.counts = store_->counts(sweep_->record.id);
    if (summary.counts.pending == 0 && summary.counts.running == 0 && !stopping())
      store_->set_sweep_state(sweep_->record.id, SweepState::Finished);
    summary.ranks = n;
    summary.finished = finished_;
    summary.finished_by_root = finished_by_root_;
    summary.finished_by_rank = finished_by_rank_;
    summary.traffic = channel_.traffic();
    summary.worker_wait_s = wait_s_;
    summary.max_worker_wait_s = max_wait_s_;
    summary.root_store_s = store_s_;
    summary.root_receive_s = channel_.receive_s();
    summary.root_idle_s = idle_s_;
    return summary;
  }

 private:
  struct Held {
    std::string key;
    Clock::time_point sent;
  };
  struct WorkerState {
    std::vector<Held> trials;  // assigned and not reported yet, in the order sent
    bool waiting = false;      // holds fewer than kTrialsPerWorker: nothing was left to claim
    bool ended = false;        // told the job is over
    bool leaving = false;
    std::set<std::string> missions;   // whose data it holds
    std::set<std::string> models;     // which retrain start models it holds
    std::set<std::string> baselines;  // which folds' fitted baselines it holds

    bool holds(const std::string& key) const {
      return std::any_of(trials.begin(), trials.end(), [&](const Held& h) { return h.key == key; });
    }
    // Forgets `key`; when it was sent.
    std::optional<Clock::time_point> take(const std::string& key) {
      auto it =
          std::find_if(trials.begin(), trials.end(), [&](const Held& h) { return h.key == key; });
      if (it == trials.end()) return std::nullopt;
      const auto sent = it->sent;
      trials.erase(it);
      return sent;
    }
  };

  bool any_busy() const {
    return std::any_of(workers_.begin(), workers_.end(),
                       [](const WorkerState& w) { return !w.trials.empty(); });
  }

  bool stopping() const {
    return cancelled_ || !fatal_.empty() || (options_.stop && options_.stop->load());
  }

  WorkerId worker_id(int rank) const {
    WorkerId id = self_;  // rank 0's host and pid hold every lease
    id.thread = rank;
    return id;
  }

  // Before the sweep exists: every worker gets its Setup with the reason and returns.
  void release_all(const std::string& reason, bool raise = true) {
    Setup refused;
    refused.refusal = reason;
    for (int i = 1; i < world_.size(); ++i) channel_.send(i, kSetup, refused);
    if (raise) throw Error(reason);
  }

  void loop() {
    auto last_claim_attempt = Clock::time_point{};
    for (;;) {
      serve();
      if (stopping()) return;
      // Rank 0 trains when there is a trial no worker asks for; the workers holding fewer
      // trials than they could (only at the end, or while leases of another process run out)
      // are retried every second.
      if (Clock::now() - last_claim_attempt > std::chrono::seconds(1)) {
        last_claim_attempt = Clock::now();
        for (int r = 1; r < world_.size(); ++r) {
          const auto& w = workers_[static_cast<std::size_t>(r)];
          if (w.waiting && !w.leaving) refill(r);
        }
        if (auto claimed = store_->claim(sweep_->record.id, worker_id(0), options_.lease_s)) {
          train_here(*claimed);
          last_claim_attempt = {};  // claim again at once
          continue;
        }
        // Nothing left to claim and nothing running: the sweep is over.
        if (!any_busy()) return;
      }
      const auto idle = Clock::now();
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      idle_s_ += since(idle);
    }
  }

  // Handles every message that has arrived, then the periodic duties.
  void serve() {
    while (auto st = channel_.poll()) handle(st->source(), st->tag());
    channel_.flush();
    const auto now = Clock::now();
    if (now - last_beat_ > std::chrono::seconds(5)) {
      last_beat_ = now;
      for (int r = 1; r < world_.size(); ++r) {
        for (const auto& h : workers_[static_cast<std::size_t>(r)].trials)
          store_->heartbeat(h.key, worker_id(r));
      }
      if (own_key_) store_->heartbeat(*own_key_, worker_id(0));
      if (store_->sweep_state(sweep_->record.id) == SweepState::Cancelled) cancelled_ = true;
    }
    report_progress(false);
  }

  void handle(int source, int tag) {
    auto& w = workers_[static_cast<std::size_t>(source)];
    switch (tag) {
      case kReport: {
        Report r = channel_.receive<Report>(source, kReport);
        wait_s_ += r.waited_s;
        max_wait_s_ = std::max(max_wait_s_, r.waited_s);
        const auto sent = r.key.empty() ? std::nullopt : w.take(r.key);
        w.leaving = w.leaving || r.leaving;
        for (const auto& [fold, json] : r.baselines) {
          baselines_.put(fold, json);
          w.baselines.insert(fold);
        }
        // The worker's next trials go out before this one's result is written.
        if (!w.leaving && !stopping()) refill(source);
        if (sent) store_report(source, r, since(*sent));
        break;
      }
      case kCheckpoint: {
        const auto c = channel_.receive<CheckpointMessage>(source, kCheckpoint);
        if (w.holds(c.key)) {
          const auto start = Clock::now();
          store_->save_checkpoint(c.key, worker_id(source), c.bytes);
          store_s_ += since(start);
        }
        break;
      }
      case kFatal: {
        const auto f = channel_.receive<Fatal>(source, kFatal);
        if (fatal_.empty()) fatal_ = "rank " + std::to_string(source) + ": " + f.message;
        for (const auto& h : w.trials) store_->release(h.key, worker_id(source));
        w.trials.clear();
        w.leaving = true;
        w.waiting = true;
        break;
      }
      default: {  // not part of the protocol: drop it
        channel_.receive<Empty>(source, tag);
        break;
      }
    }
  }

  // Tops `rank` up to kTrialsPerWorker trials, or leaves it waiting when there are none now.
  void refill(int rank) {
    auto& w = workers_[static_cast<std::size_t>(rank)];
    while (w.trials.size() < kTrialsPerWorker) {
      if (!dispatch(rank)) {
        w.waiting = true;
        return;
      }
    }
    w.waiting = false;
  }

  // Sends `rank` the next trial; false when there is none to claim.
  bool dispatch(int rank) {
    auto& w = workers_[static_cast<std::size_t>(rank)];
    auto claimed = store_->claim(sweep_->record.id, worker_id(rank), options_.lease_s);
    if (!claimed) return false;
    const TrialSpec& trial = *by_key_.at(claimed->key);
    Assignment a;
    a.trial = trial_to_text(trial);
    a.checkpoint = std::move(claimed->checkpoint);
    // A damaged checkpoint is said here, where the log is, and not sent: the rank starts afresh.
    std::string damaged;
    if (!decode_checkpoint(a.checkpoint, trial.key, &damaged) && !damaged.empty()) {
      if (options_.log) options_.log("warning: " + damaged);
      a.checkpoint.clear();
    }
    for (const auto* list : {&trial.fold.train_missions, &trial.fold.test_missions}) {
      for (const auto& m : *list) {
        if (w.missions.insert(m).second) a.data[m] = sweep_->data.at(m);
      }
    }
    if (!trial.init_trial.empty() && w.models.insert(trial.init_trial).second)
      a.init_models[trial.init_trial] = sweep_->init_models.at(trial.init_trial);
    const std::string fold = BaselineCache::key(trial.fold);
    if (!w.baselines.contains(fold)) {
      if (auto fitted = baselines_.find(fold)) {
        a.baselines[fold] = std::move(*fitted);
        w.baselines.insert(fold);
      }
    }
    channel_.post(rank, kAssignment, a);
    w.trials.push_back({trial.key, Clock::now()});
    return true;
  }

  void store_report(int rank, const Report& r, double seconds) {
    const auto start = Clock::now();
    const WorkerId id = worker_id(rank);
    if (r.interrupted) {
      if (!r.checkpoint.empty()) store_->save_checkpoint(r.key, id, r.checkpoint);
      store_->release(r.key, id);
      store_s_ += since(start);
      return;
    }
    TrialOutcome outcome;
    outcome.done = r.done;
    outcome.reason = r.reason;
    outcome.result = r.result.empty() ? nlohmann::json() : nlohmann::json::parse(r.result);
    outcome.curve = r.curve.empty() ? nlohmann::json() : nlohmann::json::parse(r.curve);
    outcome.model = r.model;
    if (!store_->finish(r.key, id, outcome, r.seconds > 0 ? r.seconds : seconds)) {
      store_s_ += since(start);
      lost_lease(r.key, rank);
      return;
    }
    ++finished_;
    count_rank(rank);
    store_s_ += since(start);
    log_trial(*by_key_.at(r.key), outcome, r.seconds, rank);
  }

  // A rank's result whose lease another worker took over meanwhile: not stored, said.
  void lost_lease(const std::string& key, int rank) {
    if (options_.log) options_.log(lost_lease_warning(key, " on rank " + std::to_string(rank)));
  }

  void count_rank(int rank) {
    if (finished_by_rank_.size() < static_cast<std::size_t>(world_.size()))
      finished_by_rank_.resize(static_cast<std::size_t>(world_.size()));
    ++finished_by_rank_[static_cast<std::size_t>(rank)];
  }

  void log_trial(const TrialSpec& trial, const TrialOutcome& outcome, double seconds, int rank) {
    if (!options_.log) return;
    options_.log(std::string(outcome.done ? "done " : "FAILED ") + trial.key.substr(0, 12) +
                 " (configuration " + std::to_string(trial.configuration + 1) + ", " +
                 trial.fold.label + ", seed " + std::to_string(trial.seed) + ") in " +
                 format_fixed(seconds, 1) + " s on rank " + std::to_string(rank) +
                 (outcome.done ? "" : ": " + outcome.reason));
  }

  // Rank 0's own trial: trained here, the workers served between its epochs.
  void train_here(const ClaimedTrial& claimed) {
    const TrialSpec& trial = *by_key_.at(claimed.key);
    const WorkerId me = worker_id(0);
    std::string damaged;
    const std::optional<an::ModelFile> resume =
        decode_checkpoint(claimed.checkpoint, trial.key, &damaged);
    if (!damaged.empty() && options_.log) options_.log("warning: " + damaged);
    own_key_ = trial.key;
    const auto start = Clock::now();
    auto last_checkpoint = start;
    TrialCallbacks callbacks;
    callbacks.on_epoch = [&](const an::EpochReport&,
                             const std::function<an::ModelFile()>& checkpoint) {
      serve();
      const bool stop = stopping();
      const auto now = Clock::now();
      if (stop || std::chrono::duration<double>(now - last_checkpoint).count() >
                      options_.checkpoint_every_s) {
        last_checkpoint = now;
        const an::ModelFile ck = checkpoint();
        if (ck.state.started()) store_->save_checkpoint(trial.key, me, an::model_file_bytes(ck));
      }
      return !stop;
    };
    std::optional<an::ModelFile> init;
    if (!trial.init_trial.empty()) {
      init = an::model_file_from_bytes(sweep_->init_models.at(trial.init_trial),
                                       "model of trial " + trial.init_trial.substr(0, 12));
    }
    const TrialOutcome outcome =
        run_trial(trial, sweep_->spec, sweep_->data, sweep_->hashes, callbacks,
                  resume ? &*resume : nullptr, &baselines_, init ? &*init : nullptr);
    own_key_.reset();
    if (outcome.interrupted) {
      store_->release(trial.key, me);
      return;
    }
    if (!store_->finish(trial.key, me, outcome, since(start))) {
      lost_lease(trial.key, 0);
      return;
    }
    ++finished_;
    ++finished_by_root_;
    count_rank(0);
    log_trial(trial, outcome, since(start), 0);
  }

  // Stops the workers' trials (the running one checkpoints, the next one goes back unstarted)
  // and waits (a little) for their reports.
  void stop_workers() {
    bool any = false;
    for (int r = 1; r < world_.size(); ++r) {
      if (!workers_[static_cast<std::size_t>(r)].trials.empty()) {
        channel_.post(r, kStop, Empty{});
        any = true;
      }
    }
    if (!any) return;
    const auto deadline = Clock::now() + std::chrono::seconds(10);
    while (any_busy() && Clock::now() < deadline) {
      while (auto st = channel_.poll()) handle(st->source(), st->tag());
      channel_.flush();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    // A worker that did not answer keeps its trials `running` under this process: the next run
    // takes them over (from the last checkpoint).
  }

  // Every worker waits for one final Assignment; after it, it finalizes MPI.
  void end_all() {
    Assignment end;
    end.end = true;
    for (int r = 1; r < world_.size(); ++r) {
      auto& w = workers_[static_cast<std::size_t>(r)];
      if (w.ended) continue;
      // A worker may still be sending; what it sends now is dropped (its trial stays pending or
      // running and is resumed by the next run).
      while (auto st = channel_.poll(r)) {
        if (st->tag() == kReport && !w.trials.empty()) {
          handle(r, st->tag());
        } else {
          channel_.receive<Empty>(r, st->tag());
        }
      }
      channel_.post(r, kAssignment, end);
      w.ended = true;
    }
    // The end is a few bytes (eager: taken at once); a dead worker never takes it, and rank 0
    // must not linger then: until it exits, a rerun on this host cannot take its trials over.
    channel_.drain(std::chrono::seconds(1));
  }

  void report_progress(bool force) {
    if (!options_.progress) return;
    const auto now = Clock::now();
    if (!force && now - last_progress_ < std::chrono::milliseconds(500)) return;
    last_progress_ = now;
    Progress p;
    p.counts = store_->counts(sweep_->record.id);
    p.elapsed_s = since(start_);
    const double n = static_cast<double>(finished_);
    p.trials_per_hour = n > 0 ? n / p.elapsed_s * 3600.0 : 0.0;
    p.eta_s = n > 0 ? static_cast<double>(p.counts.pending + p.counts.running) / (n / p.elapsed_s)
                    : std::nan("");
    options_.progress(p);
  }

  const mpi::communicator& world_;
  Channel channel_;
  const RunOptions& options_;
  const WorkerId self_;
  std::unique_ptr<PreparedSweep> sweep_;
  std::unique_ptr<TrialStore> store_;
  std::map<std::string, const TrialSpec*> by_key_;
  std::vector<WorkerState> workers_;
  std::optional<std::string> own_key_;
  BaselineCache baselines_;
  Clock::time_point start_, last_beat_, last_progress_;
  bool cancelled_ = false;
  std::string fatal_;
  std::int64_t finished_ = 0, finished_by_root_ = 0;
  std::vector<std::int64_t> finished_by_rank_;
  double wait_s_ = 0.0, max_wait_s_ = 0.0;
  double store_s_ = 0.0, idle_s_ = 0.0;
};

}  // namespace

MpiRunSummary run_sweep_mpi_root(MpiSession& mpi, const std::filesystem::path& db_path,
                                 const std::function<PreparedSweep(schema::Database&)>& prepare,
                                 const RunOptions& options) {
  if (mpi.rank() != 0)
    throw Error("run_sweep_mpi_root called on rank " + std::to_string(mpi.rank()));
  Root root(mpi, options);
  return root.run(db_path, prepare);
}

// ---- The other ranks ----

void run_sweep_mpi_worker(MpiSession& mpi, const std::function<bool()>& stop) {
  const mpi::communicator& world = mpi.impl().world;
  Channel channel(world);
  Hello hello;
  hello.host = hostname();
  hello.pid = static_cast<std::int64_t>(::getpid());
  hello.kernels = std::string(an::kernel_build());
  hello.numerics = kNumericsVersion;
  channel.send(0, kHello, hello);
  channel.wait(0, kSetup);
  const Setup setup = channel.receive<Setup>(0, kSetup);
  if (!setup.refusal.empty()) return;  // rank 0 reports why

  bool signalled = false;
  auto stop_requested = [&] {
    if (!signalled && stop && stop()) signalled = true;
    return signalled;
  };
  bool ended = false;    // the end of the job arrived
  bool stopped = false;  // rank 0 sent Stop: every trial goes back
  std::map<std::string, an::SequenceSet> data;
  std::map<std::string, an::ModelFile> init_models;
  std::deque<Assignment> queue;  // received, not started yet
  BaselineCache baselines;
  std::set<std::string> shared_baselines;  // folds whose fit rank 0 has (sent or got)
  // Takes in whatever rank 0 has sent: trials queue up (their missions' data kept), a Stop is
  // remembered, and the posted reports move on. Never blocks.
  auto take_in = [&] {
    while (!ended) {
      const auto st = channel.poll(0);
      if (!st) break;
      if (st->tag() == kAssignment) {
        Assignment a = channel.receive<Assignment>(0, kAssignment);
        if (a.end) {
          ended = true;
          break;
        }
        for (auto& [mission, set] : a.data) data[mission] = std::move(set);
        a.data.clear();
        for (const auto& [key, bytes] : a.init_models) {
          init_models[key] =
              an::model_file_from_bytes(bytes, "model of trial " + key.substr(0, 12));
        }
        a.init_models.clear();
        for (const auto& [fold, json] : a.baselines) {
          baselines.put(fold, json);
          shared_baselines.insert(fold);
        }
        a.baselines.clear();
        queue.push_back(std::move(a));
      } else if (st->tag() == kStop) {
        channel.receive<Empty>(0, kStop);
        stopped = true;
      } else {
        channel.receive<Empty>(0, st->tag());
      }
    }
    channel.flush();
  };
  try {
    const std::filesystem::path path(setup.spec_path);
    const SweepSpec spec = parse_sweep_spec(setup.spec_text, setup.spec_path,
                                            path.has_parent_path() ? path.parent_path() : ".");
    double waited_s = 0.0;  // since the last report: how long this rank had no trial
    auto report_back = [&](Report report) {
      report.leaving = stop_requested();
      report.waited_s = waited_s;
      waited_s = 0.0;
      channel.post(0, kReport, report);
    };
    report_back(Report{});  // ready: rank 0 sends the first trials
    for (;;) {
      take_in();
      if (ended) break;
      if (stopped || stop_requested()) {
        // The trials not started go back to pending untouched.
        for (const auto& a : queue) {
          Report r;
          r.key = trial_from_text(a.trial).key;
          r.interrupted = true;
          report_back(std::move(r));
        }
        queue.clear();
      }
      if (queue.empty()) {
        // Nothing to train: wait for a trial or the end of the job without spinning.
        const auto asked = Clock::now();
        auto pause = std::chrono::microseconds(20);
        while (queue.empty() && !ended) {
          take_in();
          if (!queue.empty() || ended) break;
          std::this_thread::sleep_for(pause);
          pause = std::min(pause * 2, std::chrono::microseconds(2000));
        }
        if (!stopped && !stop_requested()) waited_s += since(asked);
        continue;
      }
      const Assignment a = std::move(queue.front());
      queue.pop_front();
      const TrialSpec trial = trial_from_text(a.trial);
      const an::ModelFile* init =
          trial.init_trial.empty() ? nullptr : &init_models.at(trial.init_trial);
      // Rank 0 sent no checkpoint it could not read (dispatch()).
      const std::optional<an::ModelFile> resume = decode_checkpoint(a.checkpoint, trial.key);
      const auto start = Clock::now();
      auto last_checkpoint = start;
      std::string last_state;
      TrialCallbacks callbacks;
      callbacks.on_epoch = [&](const an::EpochReport&,
                               const std::function<an::ModelFile()>& checkpoint) {
        take_in();  // the next trial, a Stop; the last report moves on
        const bool halt = stopped || stop_requested() || ended;
        const auto now = Clock::now();
        if (halt || std::chrono::duration<double>(now - last_checkpoint).count() >
                        setup.checkpoint_every_s) {
          last_checkpoint = now;
          const an::ModelFile ck = checkpoint();
          if (ck.state.started()) {
            if (halt) {
              last_state = an::model_file_bytes(ck);  // travels with the Report
            } else {
              channel.post(0, kCheckpoint, CheckpointMessage{trial.key, an::model_file_bytes(ck)});
            }
          }
        }
        return !halt;
      };
      const TrialOutcome outcome = run_trial(trial, spec, data, setup.hashes, callbacks,
                                             resume ? &*resume : nullptr, &baselines, init);
      Report report;
      report.key = trial.key;
      report.done = outcome.done;
      report.interrupted = outcome.interrupted;
      report.reason = outcome.reason;
      report.result = outcome.result.is_null() ? "" : outcome.result.dump();
      report.curve = outcome.curve.is_null() ? "" : outcome.curve.dump();
      report.model = outcome.model;
      report.checkpoint = std::move(last_state);
      report.seconds = since(start);
      const std::string fold = BaselineCache::key(trial.fold);
      if (!shared_baselines.contains(fold)) {
        if (auto fitted = baselines.find(fold)) {
          report.baselines[fold] = std::move(*fitted);
          shared_baselines.insert(fold);
        }
      }
      if (ended) break;  // rank 0 has stopped listening
      report_back(std::move(report));
    }
  } catch (const std::exception& e) {
    channel.post(0, kFatal, Fatal{e.what()});
    // Wait for the end of the job so that every rank finalizes together.
    while (!ended) {
      take_in();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  // Rank 0 has taken every report before it ends the job (what it has not is dropped).
  channel.drain(std::chrono::seconds(2));
}

}  // namespace anemone::sweeps
