// sweep plan | run | status | results | list | cancel | delete | merge | export-model:
// architecture sweeps with cross-validation over the trial store (sweeps/, docs/sweeps.md).
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <thread>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "anemone/analysis/random.hpp"
#include "anemone/analysis/workload.hpp"
#include "anemone/logger/export.hpp"
#include "anemone/logger/recorder.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/sweeps/merge.hpp"
#include "anemone/sweeps/mpi_runner.hpp"
#include "anemone/sweeps/plan.hpp"
#include "anemone/sweeps/rank.hpp"
#include "anemone/sweeps/results.hpp"
#include "anemone/sweeps/retrain.hpp"
#include "anemone/sweeps/runner.hpp"
#include "commands.hpp"

namespace anemone::cli {
namespace {

namespace an = anemone::analysis;
namespace sw = anemone::sweeps;

nlohmann::json counts_json(const sw::TrialCounts& c) {
  return {{"pending", c.pending}, {"running", c.running}, {"done", c.done}, {"failed", c.failed}};
}

using sw::configuration_label;
using sw::rank_value;

// ---- plan ------------------------------------------------------------------------------------

struct PlanArgs {
  std::string spec;
  int workers = 1;
  int calibration_epochs = 10;
  bool json = false;
};

void run_plan(const Context& ctx, const PlanArgs& a) {
  const sw::SweepSpec spec = sw::load_sweep_spec(a.spec);
  auto db = ctx.open_db();
  const sw::PreparedSweep p =
      sw::prepare_sweep(db, spec, [&](const std::string& line) { ctx.log(line); });
  ctx.log("calibrating: one full training of the cheapest configuration, " +
          std::to_string(a.calibration_epochs) +
          " epochs of the cheapest and the dearest configuration");
  const sw::SweepEstimate e = sw::estimate_sweep(p, a.calibration_epochs);
  const auto configs = spec.configurations();
  nlohmann::json config_list = nlohmann::json::array();
  for (const auto& c : e.configurations) {
    config_list.push_back({{"configuration", c.configuration},
                           {"label", c.label},
                           {"parameters", c.parameters},
                           {"epochs", c.epochs},
                           {"epoch_s", c.epoch_s},
                           {"trial_s", c.trial_s}});
  }
  const double wall = e.upper_bound_s(a.workers);
  const double expected_wall = e.expected_s(a.workers);
  const double expected = e.expected_cpu_s;
  if (a.json) {
    print_json({{"sweep_id", p.record.id},
                {"name", spec.name},
                {"trials", p.trials.size()},
                {"configurations", configs.size()},
                {"folds", p.folds.size()},
                {"seeds", spec.seeds},
                {"workers", a.workers},
                {"estimated_s", expected_wall},
                {"estimated_cpu_s", expected},
                {"upper_bound_s", wall},
                {"epoch_share", e.epoch_share},
                {"configuration_list", config_list}});
    return;
  }
  std::cout << "sweep " << spec.name << " (" << p.record.id << "): " << p.trials.size()
            << " trials = " << configs.size() << " configuration(s) x " << p.folds.size()
            << " fold(s) (" << sw::to_string(spec.scheme) << ") x " << spec.seeds.size()
            << " seed(s)\n";
  std::printf("%-40s %10s %8s %10s\n", "configuration", "parameters", "epochs", "per trial");
  for (const auto& cfg : config_list) {
    std::printf("%-40s %10d %8d %10s\n", cfg["label"].get<std::string>().c_str(),
                cfg["parameters"].get<int>(), cfg["epochs"].get<int>(),
                duration_text(cfg["trial_s"].get<double>()).c_str());
  }
  std::cout << "estimated time with " << a.workers << " worker(s): " << duration_text(expected_wall)
            << " (a calibration trial stopped early after " << format_fixed(100 * e.epoch_share, 0)
            << " % of its epochs); at most " << duration_text(wall)
            << " if every trial runs all its epochs\n";
}

// ---- run -------------------------------------------------------------------------------------

struct RunArgs {
  std::string spec;
  int workers = 1;
  double checkpoint_every_s = 120.0;
  double lease_s = 60.0;
  bool json = false;
  bool mpi = false;
};

std::string progress_line(const sw::Progress& p) {
  const auto& c = p.counts;
  return std::to_string(c.done + c.failed) + "/" + std::to_string(c.total()) + " trials (" +
         std::to_string(c.running) + " running, " + std::to_string(c.failed) + " failed), " +
         (p.trials_per_hour > 0
              ? format_fixed(p.trials_per_hour, 0) + " trials/h, ETA " + duration_text(p.eta_s)
              : std::string("ETA ?"));
}

// The console side of a sweep run, shared by the threaded and the MPI runs: log lines, the
// progress line (redrawn on a terminal, every 10 s otherwise), and SIGINT / SIGTERM turned into a
// stop request (running trials checkpoint and go back to pending; run again to resume).
// options() captures this object: keep it alive and in place while the run lasts.
struct ConsoleRun {
  ConsoleRun(const Context& c, logger::StopSignals& s) : ctx(c), signals(s) {}
  const Context& ctx;
  logger::StopSignals& signals;
  std::atomic<bool> stop{false};
  std::string reason;  // the signal that stopped the run, empty otherwise
  const bool tty = isatty(STDERR_FILENO);
  std::chrono::steady_clock::time_point last_line{};

  sw::RunOptions options(const RunArgs& a) {
    sw::RunOptions o;
    o.checkpoint_every_s = a.checkpoint_every_s;
    o.lease_s = a.lease_s;
    o.stop = &stop;
    o.log = [this](const std::string& line) {
      if (ctx.verbose || (!tty && !ctx.quiet)) std::cerr << line << '\n';
    };
    o.progress = [this](const sw::Progress& progress) {
      if (reason.empty()) {
        reason = signals.take();
        if (!reason.empty()) {
          stop = true;
          ctx.log("\nstopping on " + reason + ": running trials checkpoint and stay pending");
        }
      }
      if (ctx.quiet) return;
      const auto now = std::chrono::steady_clock::now();
      if (tty) {
        std::cerr << "\r" << progress_line(progress) << "   " << std::flush;
      } else if (now - last_line > std::chrono::seconds(10)) {
        last_line = now;
        std::cerr << progress_line(progress) << '\n';
      }
    };
    return o;
  }
  // Ends the progress line; Error naming the signal when one stopped the run, or the trials
  // left when the run ended before every trial did (`sweep cancel`, or trials another process
  // still runs): `sweep run && report` must not report a partial sweep.
  void finish(const std::string& id, const sw::TrialCounts& c) const {
    if (tty && !ctx.quiet) std::cerr << '\n';
    const std::int64_t left = c.pending + c.running;
    if (!reason.empty()) {
      throw Error("sweep " + id + " stopped by " + reason + " with " + std::to_string(left) +
                  " trial(s) left; run the same command again to resume");
    }
    if (left > 0) {  // the run waits for other processes' trials: it was cancelled
      throw Error("sweep " + id + " was cancelled (sweep cancel) with " + std::to_string(left) +
                  " of " + std::to_string(c.total()) +
                  " trial(s) left; run the same command again to continue it");
    }
  }
};

// Under mpirun / srun: rank 0 does what run_run does over every rank (sweeps/mpi_runner.hpp);
// the other ranks serve it and print nothing, so that --json stays one document. In a build
// without MPI (ANEMONE_WITH_MPI=0, cli/CMakeLists.txt) a usage error that says so.
void run_run_mpi(const Context& ctx, const RunArgs& a, CLI::App& command) {
#if !ANEMONE_WITH_MPI
  (void)ctx;
  (void)a;
  (void)command;
  throw CLI::ValidationError(
      "--mpi", "not in this build (built without MPI; rebuild with -DANEMONE_WITH_MPI=ON)");
#else
  if (command.count("--workers") > 0) {
    throw CLI::ValidationError("--workers",
                               "does not apply with --mpi: every rank trains one trial "
                               "at a time (mpirun -n N gives N trainers)");
  }
  logger::StopSignals signals;  // mpirun forwards SIGINT / SIGTERM to every rank (docs/sweeps.md)
  sw::MpiSession mpi;           // MPI_Init: the only place anemone initializes MPI
  if (mpi.rank() != 0) {
    sw::run_sweep_mpi_worker(mpi, [&] { return !signals.take().empty(); });
    return;
  }
  ConsoleRun console{ctx, signals};
  const sw::RunOptions options = console.options(a);
  std::string id;
  auto prepare = [&](schema::Database& db) {
    const sw::SweepSpec spec = sw::load_sweep_spec(a.spec);
    sw::PreparedSweep p =
        sw::prepare_sweep(db, spec, [&](const std::string& line) { ctx.log(line); });
    id = p.record.id;
    ctx.log("sweep " + spec.name + " (" + id + "): " + std::to_string(p.trials.size()) +
            " trials, " + std::to_string(mpi.size()) + " MPI rank(s)");
    return p;
  };
  const auto start = std::chrono::steady_clock::now();
  const sw::MpiRunSummary s = sw::run_sweep_mpi_root(mpi, ctx.db_path(), prepare, options);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  console.finish(id, s.counts);
  const auto& t = s.traffic;
  const double per_trial = s.finished > 0 ? 1.0 / static_cast<double>(s.finished) : 0.0;
  if (a.json) {
    print_json(
        {{"sweep_id", id},
         {"done", s.counts.done},
         {"failed", s.counts.failed},
         {"pending", s.counts.pending},
         {"running", s.counts.running},
         {"mpi",
          {{"ranks", s.ranks},
           {"trials", s.finished},
           {"trials_rank0", s.finished_by_root},
           {"wall_s", wall},
           {"messages_sent", t.messages_sent},
           {"messages_received", t.messages_received},
           {"bytes_sent", t.bytes_sent},
           {"bytes_received", t.bytes_received},
           {"messages_per_trial",
            static_cast<double>(t.messages_sent + t.messages_received) * per_trial},
           {"bytes_per_trial", static_cast<double>(t.bytes_sent + t.bytes_received) * per_trial},
           {"worker_wait_s", s.worker_wait_s},
           {"max_worker_wait_s", s.max_worker_wait_s},
           {"trials_by_rank", s.finished_by_rank},
           {"root_store_s", s.root_store_s},
           {"root_receive_s", s.root_receive_s},
           {"root_idle_s", s.root_idle_s}}}});
  } else {
    std::cout << "sweep " << id << ": " << s.counts.done << " done, " << s.counts.failed
              << " failed of " << s.counts.total() << " trials on " << s.ranks
              << " MPI rank(s); see anemone sweep results " << id << '\n';
  }
#endif
}

void run_spec(const Context& ctx, const sw::SweepSpec& spec, const RunArgs& a) {
  std::string id;
  std::string parent;
  sw::TrialCounts counts;
  {
    auto db = ctx.open_db();
    const sw::PreparedSweep p =
        sw::prepare_sweep(db, spec, [&](const std::string& line) { ctx.log(line); });
    id = p.record.id;
    parent = p.record.parent;
    ctx.log("sweep " + spec.name + " (" + id + "): " + std::to_string(p.trials.size()) +
            " trials, " + std::to_string(a.workers) + " worker(s)");
    // SIGINT / SIGTERM: running trials checkpoint and go back to pending; run again to resume.
    logger::StopSignals signals;
    ConsoleRun console{ctx, signals};
    sw::RunOptions options = console.options(a);
    options.workers = a.workers;
    counts = sw::run_sweep(db.path(), p, options);
    console.finish(id, counts);
  }
  if (a.json) {
    nlohmann::json j = {{"sweep_id", id},
                        {"done", counts.done},
                        {"failed", counts.failed},
                        {"pending", counts.pending},
                        {"running", counts.running}};
    if (!parent.empty()) j["parent"] = parent;
    print_json(j);
  } else {
    std::cout << "sweep " << id << ": " << counts.done << " done, " << counts.failed
              << " failed of " << counts.total() << " trials; see anemone sweep results " << id
              << '\n';
  }
}

void run_run(const Context& ctx, const RunArgs& a) {
  run_spec(ctx, sw::load_sweep_spec(a.spec), a);
}

// ---- retrain ---------------------------------------------------------------------------------

struct RetrainArgs {
  std::string id;
  std::vector<std::string> missions;
  int top = 3;
  RunArgs run;
};

void run_retrain(const Context& ctx, const RetrainArgs& a) {
  sw::SweepSpec spec;
  {
    auto db = ctx.open_existing_db();
    sw::TrialStore store(db);
    const sw::SweepRecord parent = store.get_sweep(a.id);
    const sw::TrialCounts c = store.counts(parent.id);
    if (c.pending + c.running > 0) {
      throw Error("sweep " + parent.id + " is not finished (" +
                  std::to_string(c.pending + c.running) +
                  " trial(s) left): finish it with sweep run, then retrain its best");
    }
    spec = sw::retrain_spec(parent, store.trials(parent.id), a.missions, a.top,
                            sw::current_mission_names(db, parent));
    ctx.log("retraining configuration(s) " +
            fmt::format("{}", fmt::join(spec.retrain_configurations, ", ")) + " of sweep " +
            parent.id + " (the best " + std::to_string(spec.retrain_configurations.size()) +
            " by mean " + spec.rank_by.metric + " at horizon " + spec.rank_by.horizon + ")");
  }
  run_spec(ctx, spec, a.run);
}

// ---- status ----------------------------------------------------------------------------------

void run_status(const Context& ctx, const std::string& id, bool json) {
  auto db = ctx.open_existing_db();
  sw::TrialStore store(db);
  const sw::SweepRecord sweep = store.get_sweep(id);
  const sw::TrialCounts c = store.counts(sweep.id);
  const std::int64_t abandoned = c.running > 0 ? store.abandoned(sweep.id) : 0;
  // The rate over the last hour of finished trials (or since the first one, when sooner).
  const sw::TrialStore::Recent recent = store.finished_since(sweep.id, 3600.0);
  double seconds_sum = 0;
  std::int64_t finished = 0;
  for (const auto& t : store.trials(sweep.id)) {
    if (t.state == sw::TrialState::Done || t.state == sw::TrialState::Failed) {
      seconds_sum += t.seconds;
      ++finished;
    }
  }
  const double per_hour =
      recent.trials > 0 ? static_cast<double>(recent.trials) / recent.span_s * 3600.0 : 0.0;
  const double eta = sw::eta_seconds(c.pending + c.running, per_hour);
  if (json) {
    nlohmann::json j = counts_json(c);
    j["sweep_id"] = sweep.id;
    j["name"] = sweep.name;
    j["state"] = std::string(sw::to_string(sweep.state));
    j["total"] = c.total();
    j["abandoned"] = abandoned;
    j["trials_per_hour"] = per_hour;
    j["eta_s"] = std::isfinite(eta) ? nlohmann::json(eta) : nlohmann::json();
    j["mean_trial_s"] = finished > 0 ? nlohmann::json(seconds_sum / finished) : nlohmann::json();
    print_json(j);
    return;
  }
  std::cout << "sweep " << sweep.name << " (" << sweep.id << "), " << sw::to_string(sweep.state)
            << ": " << c.done << " done, " << c.failed << " failed, " << c.running << " running, "
            << c.pending << " pending of " << c.total() << "\n";
  if (abandoned > 0) {
    std::cout << abandoned << " running trial(s) held by a process that is gone (a killed run or "
              << "MPI job): the next sweep run takes them over from their checkpoints\n";
  }
  std::cout << recent.trials << " trial(s) finished in the last "
            << duration_text(recent.trials > 0 ? recent.span_s : 3600.0) << " ("
            << format_fixed(per_hour, 0) << " per hour), ETA " << duration_text(eta) << '\n';
}

// ---- results ---------------------------------------------------------------------------------

struct ResultsArgs {
  std::string id;
  bool json = false;
  std::string csv;
};

// The trials as `sweep results --json` lists them, and per fold the baselines of its first done
// trial.
nlohmann::json trials_json(const std::vector<sw::TrialRecord>& trials,
                           std::map<int, nlohmann::json>& baselines) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& t : trials) {
    nlohmann::json j = {{"key", t.key},
                        {"state", std::string(sw::to_string(t.state))},
                        {"configuration", t.configuration},
                        {"fold", t.fold_index},
                        {"fold_label", t.fold.value("label", "")},
                        {"seed", t.seed},
                        {"train_command", t.train_command},
                        {"kernels", t.kernels}};
    if (t.state == sw::TrialState::Failed) j["reason"] = t.reason;
    if (t.result.is_object()) {
      for (const char* f : {"parameters", "epochs_run", "best_epoch", "seconds"}) {
        if (t.result.contains(f)) j[f] = t.result[f];
      }
      j["metrics"] = t.result.value("metrics", nlohmann::json::object());
      if (t.state == sw::TrialState::Done && !baselines.contains(t.fold_index))
        baselines[t.fold_index] = t.result.value("baselines", nlohmann::json::object());
    }
    list.push_back(j);
  }
  return list;
}

// One row per trial, output and horizon (`sweep results --csv`).
void write_trials_csv(const std::string& path, const nlohmann::json& list,
                      const sw::SweepSpec& spec) {
  logger::write_output(path, [&](std::ostream& out) -> std::int64_t {
    out << "key,state,fold,seed,configuration,parameters,epochs_run,seconds,horizon,output,rmse,"
           "nrmse,fit_pct,max_abs\n";
    for (const auto& t : list) {
      const std::string head =
          t["key"].get<std::string>() + "," + t["state"].get<std::string>() + "," +
          std::to_string(t["fold"].get<int>()) + "," +
          std::to_string(t["seed"].get<std::uint64_t>()) + "," +
          logger::csv_field(configuration_label(t["configuration"], spec.grid)) + ",";
      if (!t.contains("metrics")) {
        out << head << ",,,,,,,,\n";
        continue;
      }
      for (const auto& [h, per] : t["metrics"].items()) {
        for (const auto& [channel, m] : per.items()) {
          out << head << t.value("parameters", 0) << ',' << t.value("epochs_run", 0) << ','
              << format_double(t.value("seconds", 0.0)) << ',' << h << ','
              << logger::csv_field(channel);
          for (const char* f : {"rmse", "nrmse", "fit_pct", "max_abs"}) {
            out << ',' << (m[f].is_number() ? format_double(m[f].get<double>()) : "");
          }
          out << '\n';
        }
      }
    }
    return static_cast<std::int64_t>(list.size());
  });
}

// The text of `sweep results`: the ranking (sweeps::rank_configurations, rank.hpp), the
// baselines by the same measure, the transfer table of a per-mission sweep.
void print_results_text(sw::TrialStore& store, const sw::SweepRecord& sweep,
                        const sw::SweepSpec& spec,
                        const std::vector<sw::RankedConfiguration>& ranked,
                        const std::map<int, nlohmann::json>& baselines,
                        const nlohmann::json& transfer) {
  std::cout << "sweep " << sweep.name << " (" << sweep.id << "), ranked by mean "
            << spec.rank_by.metric << " at horizon " << spec.rank_by.horizon
            << " (mean over outputs, then over folds and seeds)\n";
  if (!sweep.parent.empty()) {
    const auto parent = store.find_sweep(sweep.parent);
    std::cout << "retrained from sweep " << sweep.parent
              << (parent ? " (" + parent->name + ")" : std::string(" (not in this database)"))
              << ", each configuration warm-started from its models\n";
  }
  std::printf("%4s  %-40s %10s %10s %6s %6s %9s\n", "rank", "configuration", "parameters",
              spec.rank_by.metric.c_str(), "done", "failed", "train");
  for (const auto& r : ranked) {
    // A configuration without a scored trial has no rank (and no parameter count yet).
    const bool scored = r.rank > 0;
    std::printf("%4s  %-40s %10s %10s %6d %6d %9s\n", scored ? std::to_string(r.rank).c_str() : "-",
                r.label.c_str(), r.done ? std::to_string(r.parameters).c_str() : "-",
                scored ? format_fixed(r.score, 4).c_str() : "-", r.done, r.failed,
                duration_text(r.done ? r.seconds / r.done : NAN).c_str());
  }
  if (!baselines.empty()) {
    // The baselines on the same folds, by the same measure.
    std::map<std::string, std::vector<double>> b;
    for (const auto& [fold, per] : baselines) {
      for (const auto& [name, metrics] : per.items())
        b[name].push_back(rank_value(metrics, spec.rank_by));
    }
    for (const auto& [name, values] : b) {
      std::printf("      %-40s %10s %10s\n", ("baseline " + name).c_str(), "",
                  format_fixed(sw::mean_score(values), 4).c_str());
    }
  }
  if (!transfer.empty()) {
    std::cout << "\ntransfer: the best configuration of each mission, " << spec.rank_by.metric
              << " at horizon " << spec.rank_by.horizon
              << " (own mission: cross-validated; others: its fold models on the whole mission)\n";
    std::printf("%-16s %-32s", "trained on", "configuration");
    for (const auto& m : spec.missions) std::printf(" %12s", m.c_str());
    std::printf("\n");
    for (const auto& row : transfer) {
      std::printf("%-16s %-32s", row["mission"].get<std::string>().c_str(),
                  row["label"].get<std::string>().c_str());
      for (const auto& m : spec.missions) {
        std::printf(" %12s", format_fixed(row["scores"][m].get<double>(), 4).c_str());
      }
      std::printf("\n");
    }
  }
}

void run_results(const Context& ctx, const ResultsArgs& a) {
  auto db = ctx.open_existing_db();
  sw::TrialStore store(db);
  const sw::SweepRecord sweep = store.get_sweep(a.id);
  const sw::SweepSpec spec = sw::stored_spec(sweep);
  const auto trials = store.trials(sweep.id);
  // per_mission sweeps: each mission's best configuration on every mission (sweeps/results.hpp).
  nlohmann::json transfer = nlohmann::json::array();
  for (const auto& row : sw::transfer_table(db, store, sweep, spec, trials)) {
    transfer.push_back({{"mission", row.trained_on},
                        {"configuration", row.configuration},
                        {"label", row.label},
                        {"scores", row.scores}});
  }
  std::map<int, nlohmann::json> baselines;  // per fold, from its first done trial
  const nlohmann::json list = trials_json(trials, baselines);
  // The one ranking (sweeps/rank.hpp), as report and retrain rank.
  const auto ranked = sw::rank_configurations(trials, spec.rank_by, spec.grid);

  if (!a.csv.empty()) write_trials_csv(a.csv, list, spec);
  if (!a.json) {
    print_results_text(store, sweep, spec, ranked, baselines, transfer);
    return;
  }
  nlohmann::json baselines_json = nlohmann::json::array();
  for (const auto& [fold, b] : baselines)
    baselines_json.push_back({{"fold", fold}, {"baselines", b}});
  nlohmann::json ranking = nlohmann::json::array();
  for (const auto& r : ranked) {
    const bool scored = r.rank > 0;
    ranking.push_back({{"rank", scored ? nlohmann::json(r.rank) : nlohmann::json()},
                       {"configuration", r.configuration},
                       {"label", r.label},
                       {"parameters", r.parameters},
                       {"done", r.done},
                       {"failed", r.failed},
                       {"mean", scored ? nlohmann::json(r.score) : nlohmann::json()}});
  }
  print_json({{"sweep_id", sweep.id},
              {"name", sweep.name},
              {"state", std::string(sw::to_string(sweep.state))},
              {"parent", sweep.parent.empty() ? nlohmann::json() : nlohmann::json(sweep.parent)},
              {"rank_by", {{"metric", spec.rank_by.metric}, {"horizon", spec.rank_by.horizon}}},
              {"trials", list},
              {"baselines", baselines_json},
              {"ranking", ranking},
              {"transfer", transfer}});
}

// ---- list, cancel, delete, export-model ------------------------------------------------------

void run_list(const Context& ctx, bool json) {
  auto db = ctx.open_existing_db();
  sw::TrialStore store(db);
  nlohmann::json list = nlohmann::json::array();
  for (const auto& s : store.list_sweeps()) {
    nlohmann::json j = counts_json(store.counts(s.id));
    j["sweep_id"] = s.id;
    j["name"] = s.name;
    j["state"] = std::string(sw::to_string(s.state));
    j["created_at"] = s.created_at;
    j["spec"] = s.spec_path;
    j["parent"] = s.parent.empty() ? nlohmann::json() : nlohmann::json(s.parent);
    list.push_back(j);
  }
  if (json) {
    print_json({{"sweeps", list}});
    return;
  }
  if (list.empty()) std::cout << "no sweeps in " << db.path().string() << '\n';
  for (const auto& j : list) {
    std::cout << j["sweep_id"].get<std::string>() << "  " << j["name"].get<std::string>() << "  "
              << j["state"].get<std::string>() << "  " << j["done"] << " done, " << j["failed"]
              << " failed, " << j["pending"].get<long long>() + j["running"].get<long long>()
              << " left  (" << j["created_at"].get<std::string>() << ")\n";
  }
}

void register_sweep_commands(CLI::App& app, Context& ctx) {
  auto* sweep = app.add_subcommand(
      "sweep",
      "Architecture sweeps with cross-validation: many train + eval trials from one TOML spec, "
      "resumable, on worker threads (docs/sweeps.md)");
  sweep->require_subcommand(1);

  static PlanArgs plan;
  auto* p = sweep->add_subcommand(
      "plan",
      "Trials, configurations, parameter counts and the estimated time on this machine "
      "(from a short calibration of the real trainer), before committing a night");
  p->add_option("SPEC", plan.spec, "Sweep spec (TOML)")->required();
  p->add_option("--workers", plan.workers, "Workers the estimate assumes")
      ->check(CLI::Range(1, 4096));
  p->add_option("--calibration-epochs", plan.calibration_epochs,
                "Epochs timed per calibrated configuration")
      ->check(CLI::Range(1, 1000000));
  p->add_flag("--json", plan.json, "Print one JSON document");
  p->callback([&ctx] { run_plan(ctx, plan); });

  static RunArgs run;
  auto* r = sweep->add_subcommand(
      "run",
      "Run a sweep: every trial recorded as pending first, then trained and evaluated; "
      "running it again continues it (a finished sweep does nothing); exit 0 when every "
      "trial has ended, done or failed");
  r->add_option("SPEC", run.spec, "Sweep spec (TOML)")->required();
  r->add_option("--workers", run.workers,
                "Trials trained at once, one thread each (results do not depend on it)")
      ->check(CLI::Range(1, 4096));
  r->add_option("--checkpoint-every", run.checkpoint_every_s,
                "Seconds between a long trial's saved trainer states");
  r->add_option("--lease", run.lease_s,
                "Seconds without a heartbeat after which another process takes a trial over");
  r->add_flag("--json", run.json, "End with one JSON object: sweep_id, done, failed");
  r->add_flag("--mpi", run.mpi,
              "Run on the ranks of an MPI job (mpirun -n N anemone sweep run SPEC --mpi, or srun "
              "under Slurm): rank 0 alone opens the database, hands out trials and trains "
              "itself; only rank 0 prints (docs/sweeps.md)");
  r->callback([&ctx, r] {
    if (run.mpi) {
      run_run_mpi(ctx, run, *r);
    } else {
      run_run(ctx, run);
    }
  });

  static RetrainArgs retrain;
  auto* rt = app.add_subcommand(
      "retrain",
      "Retrain the best configurations of a finished sweep on new missions, each warm-started "
      "from the sweep's models, cross-validated as the sweep was: a new sweep linked to it "
      "(docs/sweeps.md)");
  rt->add_option("SWEEP_ID", retrain.id, "The sweep retrained (default: the latest)");
  rt->add_option("--mission", retrain.missions, "New mission (repeatable)")->required();
  rt->add_option("--top", retrain.top, "How many of the best configurations")
      ->check(kPositiveNumber);
  rt->add_option("--workers", retrain.run.workers, "Trials trained at once, one thread each")
      ->check(CLI::Range(1, 4096));
  rt->add_option("--checkpoint-every", retrain.run.checkpoint_every_s,
                 "Seconds between a long trial's saved trainer states");
  rt->add_option("--lease", retrain.run.lease_s,
                 "Seconds without a heartbeat after which another process takes a trial over");
  rt->add_flag("--json", retrain.run.json,
               "End with one JSON object: sweep_id, parent, done, failed");
  rt->callback([&ctx] { run_retrain(ctx, retrain); });

  static std::string status_id;
  static bool status_json = false;
  auto* st = sweep->add_subcommand(
      "status",
      "pending / running / done / failed, trials per hour and ETA (reads while a "
      "sweep runs in another process)");
  st->add_option("SWEEP_ID", status_id, "Sweep id or unique prefix (default: the latest)");
  st->add_flag("--json", status_json, "Print one JSON document");
  st->callback([&ctx] { run_status(ctx, status_id, status_json); });

  static ResultsArgs results;
  auto* res = sweep->add_subcommand(
      "results",
      "Every trial with its configuration, fold, seed, metrics at every horizon and "
      "equivalent train command; configurations ranked by the spec's rank_by");
  res->add_option("SWEEP_ID", results.id, "Sweep id or unique prefix (default: the latest)");
  res->add_flag("--json", results.json, "Print one JSON document");
  res->add_option("--csv", results.csv, "Also write one row per trial, horizon and output");
  res->callback([&ctx] { run_results(ctx, results); });

  static bool list_json = false;
  auto* ls = sweep->add_subcommand("list", "The sweeps in the database");
  ls->add_flag("--json", list_json, "Print one JSON document");
  ls->callback([&ctx] { run_list(ctx, list_json); });

  static std::string cancel_id;
  auto* cancel = sweep->add_subcommand(
      "cancel",
      "Stop a running sweep: its workers finish nothing more and leave the rest "
      "pending (run it again to continue)");
  cancel->add_option("SWEEP_ID", cancel_id, "Sweep id or unique prefix (default: the latest)");
  cancel->callback([&ctx] {
    auto db = ctx.open_existing_db();
    sw::TrialStore store(db);
    const auto s = store.get_sweep(cancel_id);
    store.set_sweep_state(s.id, sw::SweepState::Cancelled);
    std::cout << "sweep " << s.id << " cancelled\n";
  });

  static std::string delete_id;
  static bool delete_yes = false;
  auto* del = sweep->add_subcommand(
      "delete", "Delete a sweep and the trials no other sweep uses (their models too)");
  del->add_option("SWEEP_ID", delete_id, "Sweep id or unique prefix")->required()->check(kNonEmpty);
  del->add_flag("--yes", delete_yes, "Do it (without --yes: say what would be deleted)");
  del->callback([&ctx] {
    auto db = ctx.open_existing_db();
    sw::TrialStore store(db);
    const auto s = store.get_sweep(delete_id);
    const auto c = store.counts(s.id);
    if (!delete_yes) {
      std::cout << "would delete sweep " << s.id << " (" << s.name << ", " << c.total()
                << " trials, " << c.done << " done); add --yes to delete it\n";
      return;
    }
    // A run still holding trials would die on its next write ("no sweep"), its work lost.
    if (const std::int64_t live = store.live(s.id); live > 0) {
      throw Error("sweep " + s.id + " has " + std::to_string(live) +
                  " trial(s) running in another process: stop that run first (sweep cancel " +
                  s.id + ", or SIGINT to it), then delete; nothing was deleted");
    }
    store.delete_sweep(s.id);
    std::cout << "deleted sweep " << s.id << '\n';
  });

  static std::vector<std::string> merge_files;
  static bool merge_json = false;
  auto* mg = sweep->add_subcommand(
      "merge",
      "Bring the sweeps and trials of other databases (one per cluster job or laptop) into this "
      "one: idempotent; trials of another kernel build or other datasets are refused");
  mg->add_option("OTHER", merge_files, "Databases to merge from (read only)")
      ->required()
      ->check(CLI::ExistingFile);
  mg->add_flag("--json", merge_json, "Print one JSON document");
  mg->callback([&ctx] {
    auto db = ctx.open_db();
    nlohmann::json all = nlohmann::json::array();
    std::int64_t added = 0, skipped = 0, refused = 0;
    for (const auto& file : merge_files) {
      const sw::MergeSummary m = sw::merge_database(db, file);
      added += m.added();
      skipped += m.skipped();
      refused += m.refused();
      all.push_back(m.to_json());
      if (merge_json) continue;
      for (const auto& s : m.sweeps) {
        std::cout << file << ": sweep " << s.name << " (" << s.id << ")"
                  << (s.new_here ? ", new" : "") << ": " << s.added << " added, " << s.skipped
                  << " skipped, " << s.refused << " refused\n";
        for (const auto& why : s.reasons) std::cout << "  refused: " << why << '\n';
      }
      if (m.sweeps.empty()) std::cout << file << ": no sweeps\n";
    }
    if (merge_json) {
      print_json({{"added", added}, {"skipped", skipped}, {"refused", refused}, {"sources", all}});
    } else {
      std::cout << "merged " << merge_files.size() << " database(s): " << added << " added, "
                << skipped << " skipped, " << refused << " refused\n";
    }
  });

  static std::string export_key, export_out;
  auto* ex = sweep->add_subcommand(
      "export-model", "Write a done trial's model as a model file for eval, predict and model");
  ex->add_option("--trial", export_key, "Trial key or unique prefix")->required()->check(kNonEmpty);
  ex->add_option("--out", export_out, "Model file to write")->required()->type_name("MODEL");
  ex->callback([&ctx] {
    auto db = ctx.open_existing_db();
    sw::TrialStore store(db);
    std::string key;
    const an::ModelFile model =
        an::model_file_from_bytes(store.model(export_key, &key), "trial " + export_key);
    an::save_model_file(export_out, model);
    std::cout << "trial " << key.substr(0, 12) << ": model written to " << export_out << '\n';
  });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(65, register_sweep_commands);

}  // namespace anemone::cli
