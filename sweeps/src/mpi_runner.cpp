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
#include <deque>
#include <memory>
#include <optional>
#include <set>
#include <thread>
#include <vector>

#include "anemone/schema/error.hpp"
#include "anemone/sweeps/executor.hpp"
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
    receive_s_ += seconds_since(start);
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
  mpi::environment env{mpi::threading::funneled, /*abort_on_exception=*/false};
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

// Every rank says who it is before anything is prepared, so that a rank of another build is
// refused before the database is touched. The refusal naming the first rank that differs from
// rank 0, or empty.
std::string check_ranks(Channel& channel, int n) {
  std::vector<Hello> hellos(static_cast<std::size_t>(n));
  for (int i = 1; i < n; ++i) {
    const mpi::status st = channel.wait(mpi::any_source, kHello);
    hellos[static_cast<std::size_t>(st.source())] = channel.receive<Hello>(st.source(), kHello);
  }
  const std::string kernels(an::kernel_build());
  for (int i = 1; i < n; ++i) {
    const Hello& h = hellos[static_cast<std::size_t>(i)];
    const std::string who =
        "rank " + std::to_string(i) + " (" + h.host + ", pid " + std::to_string(h.pid) + ")";
    if (h.kernels != kernels) {
      // NOLINTNEXTLINE(performance-inefficient-string-concatenation): built once, then returned
      return who + " runs the " + h.kernels + " kernel build and rank 0 (" + hostname() +
             ") runs the " + kernels +
             " build, which round differently: every rank of a sweep must run the same "
             "build (nodes of one CPU type, or ANEMONE_SIMD=generic on every rank)";
    }
    if (h.numerics != kNumericsVersion) {
      return who + " runs numerics version " + std::to_string(h.numerics) + " and rank 0 version " +
             std::to_string(kNumericsVersion) + ": every rank must run the same anemone";
    }
  }
  return "";
}

// What rank 0 knows of another rank: the trials it holds and what it was sent once.
struct WorkerState {
  struct Held {
    std::string key;
    Clock::time_point sent;
  };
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

// Dispatch: rank 0's side of the trials the workers hold. Claims trials for a worker (under
// rank 0's process, `thread` = the worker's rank), sends each with its checkpoint and what the
// rank lacks of its data, start model and baselines, and keeps their leases on the heartbeat
// until they come back.
class Dispatcher {
 public:
  Dispatcher(Channel& channel, TrialStore& store, const PreparedSweep& sweep,
             const std::map<std::string, const TrialSpec*>& by_key, LeaseHeartbeat& heartbeat,
             BaselineCache& baselines, const RunOptions& options, WorkerId root, int ranks)
      : channel_(channel),
        store_(store),
        sweep_(sweep),
        by_key_(by_key),
        heartbeat_(heartbeat),
        baselines_(baselines),
        options_(options),
        root_(std::move(root)),
        workers_(static_cast<std::size_t>(ranks)) {}

  WorkerId worker_id(int rank) const {
    WorkerId id = root_;  // rank 0's host and pid hold every lease
    id.thread = rank;
    return id;
  }

  WorkerState& worker(int rank) { return workers_[static_cast<std::size_t>(rank)]; }

  bool any_busy() const {
    return std::any_of(workers_.begin(), workers_.end(),
                       [](const WorkerState& w) { return !w.trials.empty(); });
  }

  // Tops `rank` up to kTrialsPerWorker trials, or leaves it waiting when there are none now.
  void refill(int rank) {
    auto& w = worker(rank);
    while (w.trials.size() < kTrialsPerWorker) {
      if (!dispatch(rank)) {
        w.waiting = true;
        return;
      }
    }
    w.waiting = false;
  }

  // `rank` has reported `key` (or gave it back): no longer held, its lease no longer renewed
  // here. When it was sent, or nothing when `rank` did not hold it.
  std::optional<Clock::time_point> take(int rank, const std::string& key) {
    const auto sent = worker(rank).take(key);
    if (sent) heartbeat_.drop(key);
    return sent;
  }

  // Every trial `rank` holds back to pending (the rank failed outside a trial).
  void release(int rank) {
    auto& w = worker(rank);
    for (const auto& h : w.trials) {
      heartbeat_.drop(h.key);
      store_.release(h.key, worker_id(rank));
    }
    w.trials.clear();
  }

 private:
  // Sends `rank` the next trial; false when there is none to claim.
  bool dispatch(int rank) {
    auto& w = worker(rank);
    auto claimed = store_.claim(sweep_.record.id, worker_id(rank), options_.lease_s);
    if (!claimed) return false;
    heartbeat_.hold(claimed->key, worker_id(rank));
    const TrialSpec& trial = *by_key_.at(claimed->key);
    Assignment a;
    a.trial = trial_to_text(trial);
    a.checkpoint = std::move(claimed->checkpoint);
    // A damaged checkpoint is said here, where the log is, and not sent: the rank starts afresh.
    if (!a.checkpoint.empty() && !resume_checkpoint(a.checkpoint, trial.key, options_.log))
      a.checkpoint.clear();
    for (const auto* list : {&trial.fold.train_missions, &trial.fold.test_missions}) {
      for (const auto& m : *list) {
        if (w.missions.insert(m).second) a.data[m] = sweep_.data.at(m);
      }
    }
    if (!trial.init_trial.empty() && w.models.insert(trial.init_trial).second)
      a.init_models[trial.init_trial] = sweep_.init_models.at(trial.init_trial);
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

  Channel& channel_;
  TrialStore& store_;
  const PreparedSweep& sweep_;
  const std::map<std::string, const TrialSpec*>& by_key_;
  LeaseHeartbeat& heartbeat_;
  BaselineCache& baselines_;
  const RunOptions& options_;
  const WorkerId root_;
  std::vector<WorkerState> workers_;
};

// Rank 0: the scheduler. Its seams: the start (run: the ranks checked, the sweep prepared and
// announced), dispatch (the Dispatcher: trials out to the workers), collect (serve, handle,
// store_report: their messages into the store), its own trials (train_here, through the trial
// executor) and the end (stop_workers, end_all).
class Root {
 public:
  Root(MpiSession& mpi, const RunOptions& options)
      : world_(mpi.impl().world), channel_(world_), options_(options), self_(WorkerId::self(0)) {}

  MpiRunSummary run(const std::filesystem::path& db_path,
                    const std::function<PreparedSweep(schema::Database&)>& prepare) {
    const int n = world_.size();
    if (const std::string refusal = check_ranks(channel_, n); !refusal.empty())
      release_all(refusal);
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
    inputs_.emplace(TrialInputs{sweep_->spec, sweep_->data, sweep_->hashes, baselines_,
                                options_.checkpoint_every_s, options_.log});
    // Every lease of the job (rank 0's trial and the workers') is renewed on the heartbeat's
    // thread, however long rank 0's epochs take.
    heartbeat_.emplace(db_path, sweep_->record.id, heartbeat_interval(options_.lease_s));
    Setup setup;
    setup.spec_text = sweep_->spec.text;
    setup.spec_path = sweep_->spec.path.string();
    setup.hashes = sweep_->hashes;
    setup.checkpoint_every_s = options_.checkpoint_every_s;
    for (int i = 1; i < n; ++i) channel_.send(i, kSetup, setup);
    dispatcher_.emplace(channel_, *store_, *sweep_, by_key_, *heartbeat_, baselines_, options_,
                        self_, n);
    finished_by_rank_.assign(static_cast<std::size_t>(n), 0);
    start_ = Clock::now();

    try {
      loop();
    } catch (...) {
      // Whatever went wrong here, the workers are told the job is over before it is rethrown.
      stop_workers();
      end_all();
      throw;
    }
    stop_workers();
    end_all();
    report_progress(true);
    if (!fatal_.empty()) throw Error("sweep " + sweep_->record.id + ": " + fatal_);
    return summary();
  }

 private:
  MpiRunSummary summary() {
    MpiRunSummary out;
    out.counts = store_->counts(sweep_->record.id);
    if (out.counts.pending == 0 && out.counts.running == 0 && !stopping())
      store_->set_sweep_state(sweep_->record.id, SweepState::Finished);
    out.ranks = world_.size();
    out.finished = finished_;
    out.finished_by_root = finished_by_root_;
    out.finished_by_rank = finished_by_rank_;
    out.traffic = channel_.traffic();
    out.worker_wait_s = wait_s_;
    out.max_worker_wait_s = max_wait_s_;
    out.root_store_s = store_s_;
    out.root_receive_s = channel_.receive_s();
    out.root_idle_s = idle_s_;
    return out;
  }

  bool any_busy() const { return dispatcher_ && dispatcher_->any_busy(); }

  bool stopping() const {
    return cancelled() || !fatal_.empty() || (options_.stop && options_.stop->load());
  }

  bool cancelled() const { return heartbeat_ && heartbeat_->cancelled(); }

  WorkerId worker_id(int rank) const { return dispatcher_->worker_id(rank); }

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
          const auto& w = dispatcher_->worker(r);
          if (w.waiting && !w.leaving) dispatcher_->refill(r);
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
      idle_s_ += seconds_since(idle);
    }
  }

  // ---- Collect ----

  // Handles every message that has arrived, then reports progress (every half second).
  void serve() {
    while (auto st = channel_.poll()) handle(st->source(), st->tag());
    channel_.flush();
    report_progress(false);
  }

  void handle(int source, int tag) {
    auto& w = dispatcher_->worker(source);
    switch (tag) {
      case kReport: {
        Report r = channel_.receive<Report>(source, kReport);
        wait_s_ += r.waited_s;
        max_wait_s_ = std::max(max_wait_s_, r.waited_s);
        const auto sent = r.key.empty() ? std::nullopt : dispatcher_->take(source, r.key);
        w.leaving = w.leaving || r.leaving;
        for (const auto& [fold, json] : r.baselines) {
          baselines_.put(fold, json);
          w.baselines.insert(fold);
        }
        // The worker's next trials go out before this one's result is written.
        if (!w.leaving && !stopping()) dispatcher_->refill(source);
        if (sent) store_report(source, r, seconds_since(*sent));
        break;
      }
      case kCheckpoint: {
        const auto c = channel_.receive<CheckpointMessage>(source, kCheckpoint);
        if (w.holds(c.key)) {
          const auto start = Clock::now();
          store_->save_checkpoint(c.key, worker_id(source), c.bytes);
          store_s_ += seconds_since(start);
        }
        break;
      }
      case kFatal: {
        const auto f = channel_.receive<Fatal>(source, kFatal);
        if (fatal_.empty()) fatal_ = "rank " + std::to_string(source) + ": " + f.message;
        dispatcher_->release(source);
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

  // A worker's report into the store, as settle_trial() stores the trials trained here.
  // `seconds`: since the trial was sent (when the report carries no time of its own).
  void store_report(int rank, const Report& r, double seconds) {
    const auto start = Clock::now();
    const WorkerId id = worker_id(rank);
    TrialOutcome outcome;
    outcome.interrupted = r.interrupted;
    if (r.interrupted) {
      if (!r.checkpoint.empty()) store_->save_checkpoint(r.key, id, r.checkpoint);
    } else {
      outcome.done = r.done;
      outcome.reason = r.reason;
      outcome.result = r.result.empty() ? nlohmann::json() : nlohmann::json::parse(r.result);
      outcome.curve = r.curve.empty() ? nlohmann::json() : nlohmann::json::parse(r.curve);
      outcome.model = r.model;
    }
    if (settle_trial(*store_, *by_key_.at(r.key), id, outcome, r.seconds > 0 ? r.seconds : seconds,
                     options_.log, " on rank " + std::to_string(rank))) {
      ++finished_;
      ++finished_by_rank_[static_cast<std::size_t>(rank)];
    }
    store_s_ += seconds_since(start);
  }

  // ---- Rank 0's own trials ----

  // Trained here by the trial executor, the workers served between its epochs.
  void train_here(const ClaimedTrial& claimed) {
    TrialTransport transport;
    transport.between_epochs = [this] {
      serve();
      return true;
    };
    transport.stop = [this] { return stopping(); };
    if (run_claimed_trial(*store_, worker_id(0), claimed, *by_key_.at(claimed.key),
                          sweep_->init_models, *inputs_, &*heartbeat_, transport, " on rank 0")) {
      ++finished_;
      ++finished_by_root_;
      ++finished_by_rank_[0];
    }
  }

  // ---- The end ----

  // Stops the workers' trials (the running one checkpoints, the next one goes back unstarted)
  // and waits (a little) for their reports.
  void stop_workers() {
    bool any = false;
    for (int r = 1; r < world_.size(); ++r) {
      if (!dispatcher_->worker(r).trials.empty()) {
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
      auto& w = dispatcher_->worker(r);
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
    options_.progress(
        make_progress(store_->counts(sweep_->record.id), finished_, seconds_since(start_)));
  }

  const mpi::communicator& world_;
  Channel channel_;
  const RunOptions& options_;
  const WorkerId self_;
  std::unique_ptr<PreparedSweep> sweep_;
  std::unique_ptr<TrialStore> store_;
  std::map<std::string, const TrialSpec*> by_key_;
  BaselineCache baselines_;
  std::optional<TrialInputs> inputs_;
  std::optional<LeaseHeartbeat> heartbeat_;  // after store_: stopped before the store goes
  std::optional<Dispatcher> dispatcher_;     // after what it refers to
  Clock::time_point start_, last_progress_;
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

namespace {

// A worker rank: serves rank 0 until it says the job is over. Its trials run through the trial
// executor; the transport is the channel to rank 0 (checkpoints posted, the last one and the
// outcome in the Report).
class RankWorker {
 public:
  RankWorker(const mpi::communicator& world, std::function<bool()> stop)
      : channel_(world), stop_(std::move(stop)) {}

  void run() {
    Hello hello;
    hello.host = hostname();
    hello.pid = static_cast<std::int64_t>(::getpid());
    hello.kernels = std::string(an::kernel_build());
    hello.numerics = kNumericsVersion;
    channel_.send(0, kHello, hello);
    channel_.wait(0, kSetup);
    const Setup setup = channel_.receive<Setup>(0, kSetup);
    if (!setup.refusal.empty()) return;  // rank 0 reports why
    try {
      serve(setup);
    } catch (const std::exception& e) {
      channel_.post(0, kFatal, Fatal{e.what()});
      // Wait for the end of the job so that every rank finalizes together.
      while (!ended_) {
        take_in();
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    }
    // Rank 0 has taken every report before it ends the job (what it has not is dropped).
    channel_.drain(std::chrono::seconds(2));
  }

 private:
  bool stop_requested() {
    if (!signalled_ && stop_ && stop_()) signalled_ = true;
    return signalled_;
  }

  void serve(const Setup& setup) {
    const std::filesystem::path path(setup.spec_path);
    const SweepSpec spec = parse_sweep_spec(setup.spec_text, setup.spec_path,
                                            path.has_parent_path() ? path.parent_path() : ".");
    const TrialInputs inputs{spec, data_, setup.hashes, baselines_, setup.checkpoint_every_s, {}};
    report_back(Report{});  // ready: rank 0 sends the first trials
    for (;;) {
      take_in();
      if (ended_) break;
      if (stopped_ || stop_requested()) return_queued();
      if (queue_.empty()) {
        wait_for_work();
        continue;
      }
      const Assignment a = std::move(queue_.front());
      queue_.pop_front();
      Report report = train(a, inputs);
      if (ended_) break;  // rank 0 has stopped listening
      report_back(std::move(report));
    }
  }

  // Takes in whatever rank 0 has sent: trials queue up (their missions' data kept), a Stop is
  // remembered, and the posted reports move on. Never blocks.
  void take_in() {
    while (!ended_) {
      const auto st = channel_.poll(0);
      if (!st) break;
      if (st->tag() == kAssignment) {
        Assignment a = channel_.receive<Assignment>(0, kAssignment);
        if (a.end) {
          ended_ = true;
          break;
        }
        keep(a);
        queue_.push_back(std::move(a));
      } else if (st->tag() == kStop) {
        channel_.receive<Empty>(0, kStop);
        stopped_ = true;
      } else {
        channel_.receive<Empty>(0, st->tag());
      }
    }
    channel_.flush();
  }

  // What an Assignment brings once for every later trial: data, start models, baselines.
  void keep(Assignment& a) {
    for (auto& [mission, set] : a.data) data_[mission] = std::move(set);
    a.data.clear();
    for (const auto& [key, bytes] : a.init_models) {
      init_models_[key] = an::model_file_from_bytes(bytes, "model of trial " + key.substr(0, 12));
    }
    a.init_models.clear();
    for (const auto& [fold, json] : a.baselines) {
      baselines_.put(fold, json);
      shared_baselines_.insert(fold);
    }
    a.baselines.clear();
  }

  void report_back(Report report) {
    report.leaving = stop_requested();
    report.waited_s = waited_s_;
    waited_s_ = 0.0;
    channel_.post(0, kReport, report);
  }

  // The trials not started go back to pending untouched.
  void return_queued() {
    for (const auto& a : queue_) {
      Report r;
      r.key = trial_from_text(a.trial).key;
      r.interrupted = true;
      report_back(std::move(r));
    }
    queue_.clear();
  }

  // Nothing to train: waits for a trial or the end of the job without spinning.
  void wait_for_work() {
    const auto asked = Clock::now();
    auto pause = std::chrono::microseconds(20);
    while (queue_.empty() && !ended_) {
      take_in();
      if (!queue_.empty() || ended_) break;
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(2000));
    }
    if (!stopped_ && !stop_requested()) waited_s_ += seconds_since(asked);
  }

  Report train(const Assignment& a, const TrialInputs& inputs) {
    const TrialSpec trial = trial_from_text(a.trial);
    const an::ModelFile* init =
        trial.init_trial.empty() ? nullptr : &init_models_.at(trial.init_trial);
    // Rank 0 sent no checkpoint it could not read (dispatch()).
    const std::optional<an::ModelFile> resume = resume_checkpoint(a.checkpoint, trial.key, {});
    std::string last_state;
    TrialTransport transport;
    transport.between_epochs = [this] {
      take_in();  // the next trial, a Stop; the last report moves on
      return true;
    };
    transport.stop = [this] { return stopped_ || stop_requested() || ended_; };
    transport.save_checkpoint = [&](std::string bytes, bool stopping) {
      if (stopping) {
        last_state = std::move(bytes);  // travels with the Report
      } else {
        channel_.post(0, kCheckpoint, CheckpointMessage{trial.key, std::move(bytes)});
      }
    };
    ExecutedTrial executed =
        execute_trial(trial, resume ? &*resume : nullptr, init, inputs, transport);
    Report report;
    report.key = trial.key;
    report.done = executed.outcome.done;
    report.interrupted = executed.outcome.interrupted;
    report.reason = executed.outcome.reason;
    report.result = executed.outcome.result.is_null() ? "" : executed.outcome.result.dump();
    report.curve = executed.outcome.curve.is_null() ? "" : executed.outcome.curve.dump();
    report.model = std::move(executed.outcome.model);
    report.checkpoint = std::move(last_state);
    report.seconds = executed.seconds;
    const std::string fold = BaselineCache::key(trial.fold);
    if (!shared_baselines_.contains(fold)) {
      if (auto fitted = baselines_.find(fold)) {
        report.baselines[fold] = std::move(*fitted);
        shared_baselines_.insert(fold);
      }
    }
    return report;
  }

  Channel channel_;
  std::function<bool()> stop_;
  bool signalled_ = false;  // stop_ said stop once: it stays so
  bool ended_ = false;      // the end of the job arrived
  bool stopped_ = false;    // rank 0 sent Stop: every trial goes back
  std::map<std::string, an::SequenceSet> data_;
  std::map<std::string, an::ModelFile> init_models_;
  std::deque<Assignment> queue_;  // received, not started yet
  BaselineCache baselines_;
  std::set<std::string> shared_baselines_;  // folds whose fit rank 0 has (sent or got)
  double waited_s_ = 0.0;  // since the last report: how long this rank had no trial
};

}  // namespace

void run_sweep_mpi_worker(MpiSession& mpi, const std::function<bool()>& stop) {
  RankWorker(mpi.impl().world, stop).run();
}

}  // namespace anemone::sweeps
