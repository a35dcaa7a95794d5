// The MPI scheduler (mpi_runner.hpp): the only file of anemone that includes MPI headers.
//
// Protocol (every message a Boost.MPI packed archive of one struct below, one tag per kind):
//   worker -> 0   Hello       once: host, pid, kernel build, numerics version
//   0 -> worker   Setup       once: the spec's text, or why this rank is refused
//   worker -> 0   Report      "ready" (empty key) at first, then each trial's outcome; each
//                             Report asks for the next trial
//   0 -> worker   Assignment  a trial (with its checkpoint and the missions this rank lacks), or
//                             the end of the job
//   worker -> 0   Checkpoint  a running trial's trainer state, every checkpoint_every_s
//   0 -> worker   Stop        stop the running trial (checkpoint, back to pending)
//   worker -> 0   Fatal       an error outside any trial: rank 0 stops the job and reports it
// Waiting ranks poll (MPI_Iprobe and a short sleep) rather than block: Open MPI's blocking
// receive spins on a core that a trainer could use.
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
#include <optional>
#include <set>
#include <thread>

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
  template <class A>
  void serialize(A& ar, unsigned) {
    ar& end& trial& checkpoint& data& init_models;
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
  template <class A>
  void serialize(A& ar, unsigned) {
    ar& key& done& interrupted& leaving& reason& result& curve& model& checkpoint& seconds&
        waited_s;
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

class Channel {
 public:
  explicit Channel(const mpi::communicator& world) : world_(world) {}

  template <class T>
  void send(int dest, Tag tag, const T& message) {
    mpi::packed_oarchive oa(world_);
    oa << message;
    world_.send(dest, tag, oa);
    ++traffic_.messages_sent;
    traffic_.bytes_sent += static_cast<std::int64_t>(oa.size());
  }

  template <class T>
  T receive(int source, int tag) {
    mpi::packed_iarchive ia(world_);
    world_.recv(source, tag, ia);
    ++traffic_.messages_received;
    traffic_.bytes_received += static_cast<std::int64_t>(ia.size());
    T message;
    ia >> message;
    return message;
  }

  boost::optional<mpi::status> poll(int source = mpi::any_source, int tag = mpi::any_tag) {
    return world_.iprobe(source, tag);
  }

  // Waits for a message from `source` with `tag` without spinning a core: probes, then sleeps a
  // little longer each time up to 2 ms (a reply to a worker usually comes within microseconds).
  mpi::status wait(int source, int tag) {
    auto pause = std::chrono::microseconds(20);
    for (;;) {
      if (auto st = world_.iprobe(source, tag)) return *st;
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(2000));
    }
  }

  const MpiTraffic& traffic() const { return traffic_; }

 private:
  const mpi::communicator& world_;
  MpiTraffic traffic_;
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
        refusal = who + " runs the " + h.kernels + " kernel build and rank 0 (" + hostname() +
                  ") runs the " + kernels +
                  " build, which round differently: every rank of a sweep must run the same "
                  "build (nodes of one CPU type, or ANEMONE_SIMD=generic on every rank)";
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
      store_->set_sweep_state(sweep_->record.id, "finished");
    summary.ranks = n;
    summary.finished = finished_;
    summary.finished_by_root = finished_by_root_;
    summary.traffic = channel_.traffic();
    summary.worker_wait_s = wait_s_;
    summary.max_worker_wait_s = max_wait_s_;
    return summary;
  }

 private:
  struct WorkerState {
    std::optional<std::string> key;  // the trial it trains
    Clock::time_point started;
    bool waiting = false;  // asked for a trial and got none yet
    bool ended = false;    // told the job is over
    bool leaving = false;
    std::set<std::string> missions;  // whose data it holds
    std::set<std::string> models;    // which retrain start models it holds
  };

  bool any_busy() const {
    return std::any_of(workers_.begin(), workers_.end(),
                       [](const WorkerState& w) { return w.key.has_value(); });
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
      // Rank 0 trains when there is a trial nobody waits for; the workers waiting with nothing
      // to do (only at the end, or while leases of another process run out) are retried
      // every second.
      if (Clock::now() - last_claim_attempt > std::chrono::seconds(1)) {
        last_claim_attempt = Clock::now();
        for (int r = 1; r < world_.size(); ++r) {
          const auto& w = workers_[static_cast<std::size_t>(r)];
          if (w.waiting && !w.leaving) dispatch(r);
        }
        if (auto claimed = store_->claim(sweep_->record.id, worker_id(0), options_.lease_s)) {
          train_here(*claimed);
          last_claim_attempt = {};  // claim again at once
          continue;
        }
        // Nothing left to claim and nothing running: the sweep is over.
        if (!any_busy()) return;
      }
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }

  // Handles every message that has arrived, then the periodic duties.
  void serve() {
    while (auto st = channel_.poll()) handle(st->source(), st->tag());
    const auto now = Clock::now();
    if (now - last_beat_ > std::chrono::seconds(5)) {
      last_beat_ = now;
      for (int r = 1; r < world_.size(); ++r) {
        const auto& w = workers_[static_cast<std::size_t>(r)];
        if (w.key) store_->heartbeat(*w.key, worker_id(r));
      }
      if (own_key_) store_->heartbeat(*own_key_, worker_id(0));
      if (store_->sweep_state(sweep_->record.id) == "cancelled") cancelled_ = true;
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
        const std::optional<std::string> key = w.key;
        const double seconds = since(w.started);
        w.key.reset();
        w.leaving = w.leaving || r.leaving;
        // The next trial goes out before this one's result is written: the worker trains while
        // rank 0 writes.
        if (!w.leaving && !stopping()) {
          dispatch(source);
        } else {
          w.waiting = true;
        }
        if (!r.key.empty() && key && *key == r.key) store_report(source, r, seconds);
        break;
      }
      case kCheckpoint: {
        const auto c = channel_.receive<CheckpointMessage>(source, kCheckpoint);
        if (w.key && *w.key == c.key) store_->save_checkpoint(c.key, worker_id(source), c.bytes);
        break;
      }
      case kFatal: {
        const auto f = channel_.receive<Fatal>(source, kFatal);
        if (fatal_.empty()) fatal_ = "rank " + std::to_string(source) + ": " + f.message;
        if (w.key) store_->release(*w.key, worker_id(source));
        w.key.reset();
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

  // Gives `rank` the next trial, or leaves it waiting when there is none now.
  void dispatch(int rank) {
    auto& w = workers_[static_cast<std::size_t>(rank)];
    auto claimed = store_->claim(sweep_->record.id, worker_id(rank), options_.lease_s);
    if (!claimed) {
      w.waiting = true;
      return;
    }
    const TrialSpec& trial = *by_key_.at(claimed->key);
    Assignment a;
    a.trial = trial_to_text(trial);
    a.checkpoint = std::move(claimed->checkpoint);
    for (const auto* list : {&trial.fold.train_missions, &trial.fold.test_missions}) {
      for (const auto& m : *list) {
        if (w.missions.insert(m).second) a.data[m] = sweep_->data.at(m);
      }
    }
    if (!trial.init_trial.empty() && w.models.insert(trial.init_trial).second)
      a.init_models[trial.init_trial] = sweep_->init_models.at(trial.init_trial);
    channel_.send(rank, kAssignment, a);
    w.key = trial.key;
    w.started = Clock::now();
    w.waiting = false;
  }

  void store_report(int rank, const Report& r, double seconds) {
    const WorkerId id = worker_id(rank);
    if (r.interrupted) {
      if (!r.checkpoint.empty()) store_->save_checkpoint(r.key, id, r.checkpoint);
      store_->release(r.key, id);
      return;
    }
    TrialOutcome outcome;
    outcome.done = r.done;
    outcome.reason = r.reason;
    outcome.result = r.result.empty() ? nlohmann::json() : nlohmann::json::parse(r.result);
    outcome.curve = r.curve.empty() ? nlohmann::json() : nlohmann::json::parse(r.curve);
    outcome.model = r.model;
    store_->finish(r.key, id, outcome, r.seconds > 0 ? r.seconds : seconds);
    ++finished_;
    log_trial(*by_key_.at(r.key), outcome, r.seconds, rank);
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
    std::optional<an::ModelFile> resume;
    if (!claimed.checkpoint.empty()) {
      try {
        resume = an::model_file_from_bytes(claimed.checkpoint,
                                           "checkpoint of trial " + trial.key.substr(0, 12));
      } catch (const Error&) {
        resume.reset();  // a damaged checkpoint: start the trial afresh
      }
    }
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
    store_->finish(trial.key, me, outcome, since(start));
    ++finished_;
    ++finished_by_root_;
    log_trial(trial, outcome, since(start), 0);
  }

  // Stops the workers' running trials and waits (a little) for their checkpoints.
  void stop_workers() {
    bool any = false;
    for (int r = 1; r < world_.size(); ++r) {
      if (workers_[static_cast<std::size_t>(r)].key) {
        channel_.send(r, kStop, Empty{});
        any = true;
      }
    }
    if (!any) return;
    const auto deadline = Clock::now() + std::chrono::seconds(10);
    while (any_busy() && Clock::now() < deadline) {
      while (auto st = channel_.poll()) handle(st->source(), st->tag());
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    // A worker that did not answer keeps its trial `running` under this process: the next run
    // takes it over from its last checkpoint.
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
        if (st->tag() == kReport && w.key) {
          handle(r, st->tag());
        } else {
          channel_.receive<Empty>(r, st->tag());
        }
      }
      channel_.send(r, kAssignment, end);
      w.ended = true;
    }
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
  double wait_s_ = 0.0, max_wait_s_ = 0.0;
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

  bool stopped = false;
  auto stop_requested = [&] {
    if (!stopped && stop && stop()) stopped = true;
    return stopped;
  };
  try {
    const std::filesystem::path path(setup.spec_path);
    const SweepSpec spec = parse_sweep_spec(setup.spec_text, setup.spec_path,
                                            path.has_parent_path() ? path.parent_path() : ".");
    std::map<std::string, an::SequenceSet> data;
    std::map<std::string, an::ModelFile> init_models;
    BaselineCache baselines;
    Report report;  // the first one says "ready"
    double waited_s = 0.0;
    for (;;) {
      report.leaving = stop_requested();
      report.waited_s = waited_s;
      channel.send(0, kReport, report);
      const auto asked = Clock::now();
      // Between trials a Stop may still arrive for the trial just reported: skip it.
      mpi::status st;
      for (;;) {
        st = channel.wait(0, mpi::any_tag);
        if (st.tag() == kAssignment) break;
        channel.receive<Empty>(0, st.tag());
      }
      Assignment a = channel.receive<Assignment>(0, kAssignment);
      if (a.end) return;
      waited_s = since(asked);
      for (auto& [mission, set] : a.data) data[mission] = std::move(set);
      for (const auto& [key, bytes] : a.init_models) {
        init_models[key] = an::model_file_from_bytes(bytes, "model of trial " + key.substr(0, 12));
      }
      const TrialSpec trial = trial_from_text(a.trial);
      const an::ModelFile* init =
          trial.init_trial.empty() ? nullptr : &init_models.at(trial.init_trial);
      std::optional<an::ModelFile> resume;
      if (!a.checkpoint.empty()) {
        try {
          resume = an::model_file_from_bytes(a.checkpoint,
                                             "checkpoint of trial " + trial.key.substr(0, 12));
        } catch (const Error&) {
          resume.reset();
        }
      }
      const auto start = Clock::now();
      auto last_checkpoint = start;
      std::string last_state;
      bool told_to_stop = false;
      TrialCallbacks callbacks;
      callbacks.on_epoch = [&](const an::EpochReport&,
                               const std::function<an::ModelFile()>& checkpoint) {
        if (channel.poll(0, kStop)) {
          channel.receive<Empty>(0, kStop);
          told_to_stop = true;
        }
        const bool halt = told_to_stop || stop_requested();
        const auto now = Clock::now();
        if (halt || std::chrono::duration<double>(now - last_checkpoint).count() >
                        setup.checkpoint_every_s) {
          last_checkpoint = now;
          const an::ModelFile ck = checkpoint();
          if (ck.state.started()) {
            if (halt) {
              last_state = an::model_file_bytes(ck);  // travels with the Report
            } else {
              channel.send(0, kCheckpoint, CheckpointMessage{trial.key, an::model_file_bytes(ck)});
            }
          }
        }
        return !halt;
      };
      const TrialOutcome outcome = run_trial(trial, spec, data, setup.hashes, callbacks,
                                             resume ? &*resume : nullptr, &baselines, init);
      report = Report{};
      report.key = trial.key;
      report.done = outcome.done;
      report.interrupted = outcome.interrupted;
      report.reason = outcome.reason;
      report.result = outcome.result.is_null() ? "" : outcome.result.dump();
      report.curve = outcome.curve.is_null() ? "" : outcome.curve.dump();
      report.model = outcome.model;
      report.checkpoint = std::move(last_state);
      report.seconds = since(start);
    }
  } catch (const std::exception& e) {
    channel.send(0, kFatal, Fatal{e.what()});
    // Wait for the end of the job so that every rank finalizes together.
    for (;;) {
      const mpi::status st = channel.wait(0, mpi::any_tag);
      if (st.tag() == kAssignment) {
        if (channel.receive<Assignment>(0, kAssignment).end) return;
      } else {
        channel.receive<Empty>(0, st.tag());
      }
    }
  }
}

}  // namespace anemone::sweeps
