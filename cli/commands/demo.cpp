// demo: the whole pipeline on the bundled sample missions, into a folder. Every step runs this
// same binary as a real child process with the arguments a user would type, so the demo is
// also an end-to-end check of the commands; each step's output is kept in OUT/logs/.
#include <signal.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <nlohmann/json.hpp>

#include "anemone/schema/numbers.hpp"
#include "commands.hpp"
#include "process.hpp"

namespace anemone::cli {
namespace {

namespace fs = std::filesystem;

struct DemoArgs {
  std::string out = "demo_out";
  std::string samples;  // empty: find_samples()
  std::uint64_t seed = 1;
  double speed = 20.0;
  double rate = 10.0;
  bool quick = false;
};

// The sample_missions folder of the current checkout (this folder or a parent), else of the
// checkout the binary sits in (build/cli/anemone), so that no build path is compiled in.
std::string find_samples() {
  for (fs::path dir : {fs::current_path(), fs::path(self_executable()).parent_path()}) {
    for (int up = 0; up < 4; ++up, dir = dir.parent_path()) {
      if (fs::is_regular_file(dir / "sample_missions" / "vehicles" / "rov.toml")) {
        return (dir / "sample_missions").string();
      }
      if (dir == dir.parent_path()) break;
    }
  }
  return "sample_missions";  // prepare() says it is not there
}

// The test missions, flown under the autopilot and recorded live; the model trains on sysid.
const std::vector<std::string> kTests = {"approach", "transit"};

class Demo {
 public:
  Demo(const Context& ctx, const DemoArgs& args)
      : ctx_(ctx), args_(args), out_(args.out), db_((out_ / "anemone.db").string()) {
    if (args_.samples.empty()) args_.samples = find_samples();
  }

  void run() {
    prepare();
    const auto start = std::chrono::steady_clock::now();
    // The missions flown under the autopilot are recorded live; the identification trial is
    // written into the database directly (simulate --mission), which also stores how each axis
    // was commanded (axis_control; a UDP stream carries no such record).
    for (const std::string& plan : kTests) record(plan);
    std::vector<std::string> sysid = {
        "simulate", "--plan", "sysid", "--mission", "sysid", "--seed", std::to_string(args_.seed),
        "--json"};
    if (args_.quick) sysid.insert(sysid.end(), {"--duration", "60"});
    step("simulate_sysid", sysid);
    for (const std::string plan : {"sysid", "transit", "approach"}) {
      step("sync_" + plan, {"sync", "--mission", plan, "--rate", format_double(args_.rate),
                            "--derive", "depth_rate,heading_rate", "--json"});
      step("export_" + plan, {"export", "--mission", plan, "--format", "csv", "--out",
                              (out_ / (plan + "_dataset.csv")).string()});
    }
    // Identify the vehicle on the open-loop trial, test it on the missions flown under the
    // autopilot (closed loop: tau_N mirrors the yaw disturbance the autopilot cancels).
    const std::string model = (out_ / "sysid.model").string();
    std::vector<std::string> train = {"train",
                                      "--mission",
                                      "sysid",
                                      "--rate",
                                      format_double(args_.rate),
                                      "--horizon",
                                      "5",
                                      "--seed",
                                      std::to_string(args_.seed),
                                      "--out",
                                      model,
                                      "--json"};
    if (args_.quick) train.insert(train.end(), {"--epochs", "20"});
    step("train", train);
    // Positions are judged at a finite horizon: heading and depth integrate the rates, so a free
    // run of them drifts without bound (docs/evaluation.md).
    for (const std::string& test : kTests) {
      step("eval_h5_" + test,
           {"eval", "--model", model, "--mission", test, "--horizon", "5", "--json",
            "--export-predictions", (out_ / ("predictions_h5_" + test + ".csv")).string()});
    }
    // Free-run simulation is judged on the rates, which do not integrate: a second model of
    // depth_rate and heading_rate (derived by the synchronizer) from the same controls.
    const std::string rates = (out_ / "sysid_rates.model").string();
    std::vector<std::string> train_rates = {"train",
                                            "--mission",
                                            "sysid",
                                            "--rate",
                                            format_double(args_.rate),
                                            "--outputs",
                                            "depth_rate,heading_rate",
                                            "--seed",
                                            std::to_string(args_.seed),
                                            "--out",
                                            rates,
                                            "--json"};
    if (args_.quick) train_rates.insert(train_rates.end(), {"--epochs", "20"});
    step("train_rates", train_rates);
    for (const std::string& test : kTests) {
      step("eval_hinf_" + test,
           {"eval", "--model", rates, "--mission", test, "--horizon", "inf", "--json",
            "--export-predictions", (out_ / ("predictions_hinf_" + test + ".csv")).string()});
    }
    step("model_show", {"model", "show", model});
    // An architecture sweep on the same missions and the same split (small.toml finds them by
    // name and imports nothing).
    step("sweep_run", {"sweep", "run", sweep_spec(), "--workers", "2", "--json"});
    step("sweep_results", {"sweep", "results", "--csv", (out_ / "sweep_trials.csv").string()});
    // Reports: the single model on the approach, and the sweep (docs/reports.md); a build
    // without Qt (ANEMONE_WITH_QT=0, cli/CMakeLists.txt) has no reports.
#if ANEMONE_WITH_QT
    step("report_model", {"report", "--model", model, "--mission", "approach", "--horizons",
                          "5,inf", "--out", (out_ / "report_model").string()});
    step("report_sweep", {"report", "--out", (out_ / "report_sweep").string()});
#else
    ctx_.log("demo: no reports: not in this build (built without Qt)");
#endif
    step("missions", {"missions", "--json"});
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    summary();
    std::cout << "demo finished in " << format_fixed(seconds, 1) << " s; results in "
              << out_.string() << "/ (database anemone.db, logs/ has every step's output)\n";
  }

 private:
  void prepare() {
    if (!fs::is_regular_file(fs::path(args_.samples) / "vehicles" / "rov.toml")) {
      throw Error(args_.samples +
                  ": not the sample_missions folder (no vehicles/rov.toml); pass --samples DIR");
    }
    std::error_code ec;
    if (fs::exists(out_, ec) && !fs::is_directory(out_, ec))
      throw Error(out_.string() + ": exists and is not a folder (--out names the demo's folder)");
    fs::create_directories(out_ / "logs", ec);
    if (ec)
      throw Error("cannot create the folder " + (out_ / "logs").string() + ": " + ec.message());
    // The demo starts over in its own folder: a previous run's database is replaced.
    for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(db_ + suffix);
    ctx_.log("demo: writing into " + out_.string());
  }

  // Runs `anemone --db DB ARGS...` to completion; its stdout goes to logs/NAME.out.
  void step(const std::string& name, std::vector<std::string> args) {
    ctx_.log("demo: anemone " + join(args));
    std::vector<std::string> argv = {self_executable(), "--db", db_};
    argv.insert(argv.end(), args.begin(), args.end());
    ChildProcess child(argv, (out_ / "logs" / (name + ".out")).string());
    int code = child.stop(0);  // signal 0: just wait
    write_log(name, child.log());
    if (code != 0) {
      throw Error("demo step '" + name + "' failed with exit code " + std::to_string(code) + ": " +
                  last_line(child.log()) + " (see " + (out_ / "logs" / (name + ".err")).string() +
                  ")");
    }
  }

  // A live recording: a real recorder process listens on a free loopback port, the simulator
  // streams the plan to it over UDP, and SIGINT closes the mission.
  void record(const std::string& plan) {
    const std::string config = (fs::path(args_.samples) / "vehicles" / "rov.toml").string();
    ctx_.log("demo: recording " + plan + " live over UDP");
    ChildProcess recorder(
        {self_executable(), "--db", db_, "record", "--mission", plan, "--config", config, "--udp",
         "127.0.0.1:0", "--task", plan, "--site", "simulated", "--json"},
        (out_ / "logs" / ("record_" + plan + ".out")).string());
    std::string line = recorder.wait_for_line("listening on udp ", 30.0);
    std::string address = line.substr(std::string("listening on udp ").size());
    std::vector<std::string> sim = {"simulate",
                                    "--plan",
                                    plan,
                                    "--seed",
                                    std::to_string(args_.seed),
                                    "--udp",
                                    address,
                                    "--speed",
                                    format_double(args_.speed),
                                    "--json"};  // its summary holds the plan's axis_control
    if (args_.quick) sim.insert(sim.end(), {"--duration", "60"});
    try {
      step("simulate_" + plan, sim);
    } catch (...) {
      recorder.stop(SIGINT);
      throw;
    }
    int code = recorder.stop(SIGINT);
    write_log("record_" + plan, recorder.log());
    if (code != 0) {
      throw Error("the recorder of '" + plan + "' exited with code " + std::to_string(code) + ": " +
                  last_line(recorder.log()));
    }
  }

  // sample_missions/sweeps/small.toml, or with --quick a copy with 100 epochs per trial instead
  // of its 3000 (written beside the logs; its paths still resolve, the missions exist).
  std::string sweep_spec() const {
    const fs::path spec = fs::path(args_.samples) / "sweeps" / "small.toml";
    if (!args_.quick) return spec.string();
    std::ifstream in(spec, std::ios::binary);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string from = "epochs = 3000";
    const auto at = text.find(from);
    if (at == std::string::npos) throw Error(spec.string() + ": no '" + from + "' line to shorten");
    text.replace(at, from.size(), "epochs = 100");
    text.insert(0, "# demo --quick: " + spec.string() + " with 100 epochs per trial\n");
    const fs::path copy = out_ / "logs" / "small_quick.toml";
    std::ofstream(copy, std::ios::binary) << text;
    // Relative paths in the copy would be relative to its own folder: make them absolute.
    return rewrite_paths(copy, fs::absolute(spec.parent_path()));
  }

  static std::string rewrite_paths(const fs::path& file, const fs::path& base) {
    std::ifstream in(file, std::ios::binary);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (const std::string key : {"mapping = \"", "dir = \""}) {
      for (auto at = text.find(key); at != std::string::npos; at = text.find(key, at + 1)) {
        const auto begin = at + key.size();
        if (text.compare(begin, 1, "/") != 0) text.insert(begin, base.string() + "/");
      }
    }
    std::ofstream(file, std::ios::binary) << text;
    return file.string();
  }

  // What the demo found, in a few lines: the model beside the baselines at 5 s on each test
  // mission, where a baseline wins and why when the autopilot held the heading, and the sweep's
  // best configuration.
  void summary() const {
    std::cout << "\nsummary: recorded transit and approach live over UDP and simulated the sysid "
                 "trial (open loop); trained on sysid, tested on the approach and the transit\n";
    for (const std::string& test : kTests) {
      const auto eval = read_json("eval_h5_" + test);
      if (!eval.is_object() || !eval.contains("outputs")) continue;
      for (const auto& [channel, m] : eval["outputs"].items()) {
        const double net = m.value("rmse", NAN);
        std::string line = "  " + test + ", 5 s ahead, " + channel + ": network RMSE " +
                           format_fixed(net, 3) + " " + m.value("unit", "");
        std::string winners;
        for (const char* b : {"hold", "arx"}) {
          const auto& bm = eval["baselines"][b][channel];
          if (!bm.is_object()) continue;
          const double v = bm.value("rmse", NAN);
          line += ", " + std::string(b) + " " + format_fixed(v, 3);
          if (v < net) winners += (winners.empty() ? "" : " and ") + std::string(b);
        }
        std::cout << line
                  << (winners.empty()
                          ? " (the network wins)"
                          : " (" + winners +
                                (winners.find(" and ") == std::string::npos ? " wins" : " win") +
                                std::string(": the network adds nothing here)"))
                  << '\n';
      }
      const std::string held = autopilot_line(test);
      if (!held.empty()) std::cout << "  " << held << '\n';
    }
    for (const std::string& test : kTests) {
      const auto free_run = read_json("eval_hinf_" + test);
      if (!free_run.is_object() || !free_run.contains("outputs")) continue;
      for (const auto& [channel, m] : free_run["outputs"].items()) {
        const double net = m.value("rmse", NAN);
        const double hold = free_run["baselines"]["hold"][channel].value("rmse", NAN);
        std::cout << "  " << test << ", free run, " << channel << ": network RMSE "
                  << format_fixed(net, 3) << " " << m.value("unit", "") << ", hold "
                  << format_fixed(hold, 3) << (hold < net ? " (hold wins)" : " (the network wins)")
                  << '\n';
      }
    }
    std::cout << "  positions are read 5 s ahead and rates in free run: heading and depth "
                 "integrate the rates, so their free run drifts without bound "
                 "(docs/evaluation.md)\n";
    // The sweep's best configuration(s), as sweep results ranks them (sweeps/rank.hpp): its
    // heading, the column titles and every row of rank 1 (a tie shares it).
    std::ifstream results(out_ / "logs" / "sweep_results.out", std::ios::binary);
    bool rows = false;
    for (std::string line; std::getline(results, line);) {
      if (!rows || line.rfind("   1  ", 0) == 0) std::cout << "  " << line << '\n';
      rows = rows || line.rfind("rank ", 0) == 0;
    }
    std::cout << "  files: " << (out_ / "sysid.model").string() << ", predictions_h*.csv, "
              << (out_ / "sweep_trials.csv").string();
#if ANEMONE_WITH_QT
    std::cout << "; reports in " << (out_ / "report_model").string() << "/ and "
              << (out_ / "report_sweep").string() << "/ (report.html, report.pdf, ...)";
#endif
    std::cout << '\n';
  }

  nlohmann::json read_json(const std::string& name) const {
    std::ifstream in(out_ / "logs" / (name + ".out"), std::ios::binary);
    return nlohmann::json::parse(in, nullptr, false);
  }

  // One line when the test mission's heading was held by the autopilot, else empty. How each
  // axis was commanded comes from the mission's axis_control (missions --json), and for a
  // mission recorded over UDP, which carries none, from the simulator's summary of the plan it
  // streamed (simulate --json).
  std::string autopilot_line(const std::string& mission) const {
    nlohmann::json axes;
    std::string source = "the mission's axis_control";
    const auto missions = read_json("missions");
    if (missions.is_object() && missions["missions"].is_array()) {
      for (const auto& m : missions["missions"]) {
        if (m.value("name", "") == mission && m["axis_control"].is_array())
          axes = m["axis_control"];
      }
    }
    if (!axes.is_array() || axes.empty()) {
      const auto sim = read_json("simulate_" + mission);
      if (sim.is_object() && sim["axis_control"].is_array()) axes = sim["axis_control"];
      source = "the simulator's axis_control of the plan it sent: a UDP recording has none";
    }
    if (!axes.is_array()) return "";
    for (const auto& a : axes) {
      if (!a.is_object() || a.value("axis", "") != "heading" || a.value("mode", "") != "autopilot")
        continue;
      const std::string note = a.value("note", "");
      return mission + ": heading held by the autopilot (" + (note.empty() ? "" : note + ", ") +
             source +
             "), so hold is the honest bar there: an input-output model predicts the turns the "
             "thrust would cause, which the autopilot cancels";
    }
    return "";
  }

  void write_log(const std::string& name, const std::string& text) {
    std::ofstream(out_ / "logs" / (name + ".err"), std::ios::binary) << text;
  }

  static std::string last_line(const std::string& text) {
    auto end = text.find_last_not_of('\n');
    if (end == std::string::npos) return "";
    auto begin = text.rfind('\n', end);
    return text.substr(begin == std::string::npos ? 0 : begin + 1, end + 1 - (begin + 1));
  }

  static std::string join(const std::vector<std::string>& args) {
    std::string s;
    for (const auto& a : args) s += (s.empty() ? "" : " ") + a;
    return s;
  }

  const Context& ctx_;
  DemoArgs args_;
  fs::path out_;
  std::string db_;
};

void register_demo(CLI::App& app, Context& ctx) {
  static DemoArgs args;
  auto* cmd = app.add_subcommand(
      "demo",
      "Run the whole pipeline on the bundled sample missions into a folder: record the "
      "simulated transit and approach live over UDP (a real recorder process), simulate the "
      "open-loop identification trial (sysid) into the database, synchronize, export, train a "
      "dynamic network on sysid and evaluate it on the approach and the transit (the summary "
      "says where the autopilot held the heading, so that hold is the honest bar there), then "
      "run the small architecture sweep (sample_missions/sweeps/small.toml) on them. The folder "
      "gets its own database (replaced on each run) and logs/.");
  cmd->add_option("--out", args.out, "Output folder")->type_name("DIR");
  cmd->add_option("--samples", args.samples,
                  "The sample_missions folder (vehicles/rov.toml); default: the one of the "
                  "current checkout (this folder or a parent), else of the checkout holding this "
                  "binary")
      ->type_name("DIR")
      ->default_str("sample_missions");
  cmd->add_option("--seed", args.seed, "Simulator seed")->check(kSeed);
  cmd->add_option("--speed", args.speed, "Replay speed of the simulated missions over UDP");
  cmd->add_option("--rate", args.rate, "Dataset grid rate in Hz");
  cmd->add_flag("--quick", args.quick, "Shorter missions (60 s each) and sweep trials, for tests");
  cmd->callback([&ctx] { Demo(ctx, args).run(); });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(90, register_demo);

}  // namespace anemone::cli
