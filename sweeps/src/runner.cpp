#include "anemone/sweeps/runner.hpp"

#include <chrono>
#include <mutex>
#include <thread>

#include "anemone/logger/hash.hpp"
#include "anemone/logger/importer.hpp"
#include "anemone/logger/mapping.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/sweeps/retrain.hpp"

namespace anemone::sweeps {
namespace {

namespace an = anemone::analysis;
using Clock = std::chrono::steady_clock;

}  // namespace

PreparedSweep prepare_sweep(schema::Database& db, const SweepSpec& spec,
                            const std::function<void(const std::string&)>& log) {
  PreparedSweep p;
  p.spec = spec;
  logger::MissionStore store(db);
  for (const auto& imp : spec.imports) {
    if (store.find_mission(imp.mission)) continue;
    if (log) log("importing mission '" + imp.mission + "' from " + imp.dir.string());
    logger::ImportOptions options;
    options.dir = imp.dir;
    options.mission = imp.mission;
    try {
      logger::import_files(store, logger::load_mapping(imp.mapping), options);
    } catch (const Error&) {
      // Another process running the same spec imported it meanwhile (an import is one
      // transaction: the mission is there whole); anything else is this import's failure.
      if (!store.find_mission(imp.mission)) throw;
      if (log) log("mission '" + imp.mission + "' was imported by another process meanwhile");
    }
  }
  const an::TrainJob job = an::make_train_job(spec.fixed);
  if (!(job.dataset.rate_hz > 0)) {
    throw Error("the sweep spec needs [data] rate (the grid rate in Hz)");
  }
  for (const auto& m : spec.missions) {
    std::vector<std::string> hashes;
    p.data[m] = an::load_sequences(store, {m}, job.dataset, "", &hashes, log);
    p.hashes[m] = hashes.front();
  }
  p.folds = make_folds(spec, p.data);
  InitTrials init;
  if (!spec.retrain_parent.empty()) {
    TrialStore trials_store(db);
    const SweepRecord parent = trials_store.get_sweep(spec.retrain_parent);
    const auto parent_trials = trials_store.trials(parent.id);
    init = warm_start_trials(spec, stored_spec(parent), parent_trials);
    for (const auto& [slot, key] : init) {
      if (!p.init_models.contains(key)) p.init_models[key] = trials_store.model(key);
    }
    p.record.parent = parent.id;
  }
  p.trials = plan_trials(spec, p.folds, p.hashes, init);

  nlohmann::json datasets(p.hashes);
  nlohmann::json folds = nlohmann::json::array();
  for (const auto& f : p.folds) folds.push_back(f.to_json());
  p.record.name = spec.name;
  p.record.spec_path = spec.path.string();
  p.record.spec_text = spec.text;
  p.record.spec_json = spec.canonical();
  p.record.datasets = datasets;
  p.record.folds = folds;
  p.record.kernels = std::string(an::kernel_build());
  p.record.id = logger::sha256_hex(
                    nlohmann::json{{"spec", p.record.spec_json}, {"datasets", datasets}}.dump())
                    .substr(0, 16);
  return p;
}

TrialCounts run_sweep(const std::filesystem::path& db_path, const PreparedSweep& sweep,
                      const RunOptions& options) {
  if (options.workers < 1) throw Error("--workers must be >= 1");
  auto db = schema::Database::open(db_path);
  TrialStore store(db);
  store.register_sweep(sweep.record, sweep.trials);
  const std::string& id = sweep.record.id;
  std::map<std::string, const TrialSpec*> by_key;
  for (const auto& t : sweep.trials) by_key[t.key] = &t;

  BaselineCache baselines;
  const TrialInputs inputs{
      sweep.spec, sweep.data, sweep.hashes, baselines, options.checkpoint_every_s, options.log};
  // Every worker's lease is renewed here, whatever its trial is doing.
  LeaseHeartbeat heartbeat(db_path, id, heartbeat_interval(options.lease_s));
  std::atomic<bool> cancelled{false};
  std::atomic<int> running_workers{options.workers};
  std::atomic<std::int64_t> finished_here{0};
  std::mutex error_mutex;
  std::string worker_error;
  auto stopping = [&] {
    if (heartbeat.cancelled()) cancelled = true;
    return cancelled || (options.stop && options.stop->load());
  };

  auto work = [&](int thread) {
    struct Done {  // counts this worker out however it ends
      std::atomic<int>& n;
      ~Done() { --n; }
    } done{running_workers};
    try {
      auto wdb = schema::Database::open(db_path);
      TrialStore ws(wdb);
      const WorkerId me = WorkerId::self(thread);
      TrialTransport transport;
      transport.stop = stopping;
      while (!stopping()) {
        if (ws.sweep_state(id) == SweepState::Cancelled) {
          cancelled = true;
          break;
        }
        auto claimed = ws.claim(id, me, options.lease_s);
        if (!claimed) {
          // Nothing to claim. Trials another process runs (two `sweep run`s of one spec) are
          // waited for, so that the run returns when the sweep has finished: their leases pass
          // to this worker when that process dies (claim() above), and `sweep run && sweep
          // report` never reports a partial sweep.
          if (ws.counts(id).running == 0) break;
          for (int i = 0; i < 20 && !stopping(); ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
          continue;
        }
        const TrialSpec& trial = *by_key.at(claimed->key);
        if (run_claimed_trial(ws, me, *claimed, trial, sweep.init_models, inputs, &heartbeat,
                              transport))
          ++finished_here;
      }
    } catch (const std::exception& e) {
      std::lock_guard lock(error_mutex);
      if (worker_error.empty()) worker_error = e.what();
    }
  };

  const auto start = Clock::now();
  std::vector<std::thread> workers;
  workers.reserve(static_cast<std::size_t>(options.workers));
  for (int i = 0; i < options.workers; ++i) workers.emplace_back(work, i);
  auto report = [&] {
    if (options.progress)
      options.progress(make_progress(store.counts(id), finished_here.load(), seconds_since(start)));
  };
  // The workers end when nothing is left to claim; until then, report progress.
  while (running_workers > 0) {
    report();
    for (int i = 0; i < 10 && running_workers > 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  for (auto& w : workers) w.join();
  report();
  if (!worker_error.empty()) throw Error("sweep " + id + ": " + worker_error);
  TrialCounts counts = store.counts(id);
  if (counts.pending == 0 && counts.running == 0) store.set_sweep_state(id, SweepState::Finished);
  return counts;
}

}  // namespace anemone::sweeps
