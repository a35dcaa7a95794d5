// train, eval, predict and model through the real binary on a simulated mission.
#include <algorithm>
#include <cmath>
#include <sstream>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "support.hpp"

using anemone::test::run_anemone;

namespace {

// One database with two short simulated missions, shared by the tests of this file.
struct Fixture {
  anemone::test::TempDir dir;
  std::string db = (dir / "m.db").string();
  Fixture() {
    for (const char* plan : {"transit", "approach"}) {
      auto r = run_anemone({"--db", db, "simulate", "--plan", plan, "--mission", plan, "--duration",
                            "60", "--seed", "3"});
      REQUIRE(r.exit_code == 0);
    }
  }
  anemone::test::RunResult train(const std::string& out, const std::string& epochs,
                                 std::vector<std::string> extra = {}) const {
    std::vector<std::string> args = {"--db",   db,      "train",      "--mission", "transit",
                                     "--rate", "10",    "--hidden",   "4",         "--epochs",
                                     epochs,   "--out", out,          "--window",  "200",
                                     "--seed", "5",     "--patience", "0"};
    args.insert(args.end(), extra.begin(), extra.end());
    return run_anemone(args);
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

std::vector<std::vector<std::string>> read_csv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::string field;
    std::istringstream ls(line);
    while (std::getline(ls, field, ',')) fields.push_back(field);
    rows.push_back(fields);
  }
  return rows;
}

}  // namespace

TEST_CASE("train writes a model that eval measures beside the baselines", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "a.model").string();
  auto r = f.train(model, "8", {"--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto summary = nlohmann::json::parse(r.out);
  // 599 samples are one batch of windows: the default (--cv-folds auto) picks the epoch count
  // over 3 folds of up to 8 epochs each (their curves: the start, then every epoch), then trains
  // that many on all the data.
  REQUIRE(summary.contains("cv"));
  REQUIRE(summary["cv"]["fold_val_curves"].size() == 3);
  for (const auto& c : summary["cv"]["fold_val_curves"]) CHECK(c.size() == 9);
  const int chosen = summary["cv"]["epochs"];
  CHECK(chosen >= 0);
  CHECK(chosen <= 8);
  CHECK(summary["epochs_run"] == std::max(chosen, 1));
  CHECK(summary["learning_curve"]["train"].size() == summary["epochs_run"]);
  CHECK(summary["max_pole"].get<double>() < 1.0);

  auto e = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                        "--horizon", "5", "--json"});
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  auto j = nlohmann::json::parse(e.out);
  CHECK(j["horizon_s"] == 5.0);
  CHECK(j["warmup_s"].get<double>() == Approx(0.5));
  for (const char* channel : {"depth", "heading"}) {
    const auto& o = j["outputs"][channel];
    CHECK(o["rmse"].get<double>() >= 0);
    CHECK(o.contains("nrmse"));
    CHECK(o.contains("fit_pct"));
    CHECK(o.contains("max_abs"));
    for (const char* baseline : {"hold", "training_mean", "arx"}) {
      CHECK(j["baselines"][baseline][channel]["rmse"].get<double>() >= 0);
    }
  }
  CHECK(j["outputs"]["depth"]["unit"] == "m");
  CHECK(j["outputs"]["heading"]["unit"] == "deg");
}

TEST_CASE("the predictions CSV reproduces the reported RMSE", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "b.model").string();
  REQUIRE(f.train(model, "4").exit_code == 0);
  auto csv = (f.dir / "pred.csv").string();
  auto e = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                        "--horizon", "inf", "--json", "--export-predictions", csv});
  REQUIRE(e.exit_code == 0);
  auto j = nlohmann::json::parse(e.out);
  auto rows = read_csv(anemone::test::read_file(csv));
  REQUIRE(rows.size() > 100);
  REQUIRE(rows[0] == std::vector<std::string>{"segment", "time_s", "warmup", "depth", "depth_model",
                                              "heading", "heading_model"});
  double sum = 0;
  long n = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (rows[i][2] == "1") continue;
    double e_depth = std::stod(rows[i][3]) - std::stod(rows[i][4]);
    sum += e_depth * e_depth;
    ++n;
  }
  CHECK(n == j["samples"].get<long>());
  CHECK(std::sqrt(sum / static_cast<double>(n)) ==
        Approx(j["outputs"]["depth"]["rmse"].get<double>()).epsilon(1e-12));
}

TEST_CASE("a resumed training matches an uninterrupted one exactly", "[cli][model]") {
  auto& f = fixture();
  auto straight = (f.dir / "straight.model").string();
  auto resumed = (f.dir / "resumed.model").string();
  REQUIRE(f.train(straight, "6").exit_code == 0);
  REQUIRE(f.train(resumed, "3").exit_code == 0);
  auto r = f.train(resumed, "6", {"--resume"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.find("resuming") != std::string::npos);
  auto a = run_anemone({"model", "show", straight, "--json"});
  auto b = run_anemone({"model", "show", resumed, "--json"});
  REQUIRE(a.exit_code == 0);
  REQUIRE(b.exit_code == 0);
  auto ja = nlohmann::json::parse(a.out);
  auto jb = nlohmann::json::parse(b.out);
  CHECK(ja["layers"] == jb["layers"]);
  CHECK(ja["training"]["learning_curve"] == jb["training"]["learning_curve"]);
}

TEST_CASE("predict drives the model with controls alone", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "c.model").string();
  // A zero initial state: from a mission, an observer model would start where the measured
  // outputs put it, which a controls file cannot (docs/engine.md, Initial state).
  REQUIRE(f.train(model, "2", {"--initial-state", "zero"}).exit_code == 0);
  auto out = (f.dir / "sim.csv").string();
  REQUIRE(run_anemone(
              {"--db", f.db, "predict", "--model", model, "--mission", "approach", "--out", out})
              .exit_code == 0);
  auto rows = read_csv(anemone::test::read_file(out));
  REQUIRE(rows.size() > 100);
  CHECK(rows[0] == std::vector<std::string>{"segment", "time_s", "tau_x", "tau_z", "tau_N",
                                            "depth_model", "heading_model"});
  // The same controls from a CSV file give the same outputs.
  auto controls = (f.dir / "controls.csv").string();
  std::string text = "tau_x,tau_z,tau_N\n";
  for (std::size_t i = 1; i < rows.size() && rows[i][0] == "0"; ++i) {
    text += rows[i][2] + "," + rows[i][3] + "," + rows[i][4] + "\n";
  }
  anemone::test::write_file(controls, text);
  auto out2 = (f.dir / "sim2.csv").string();
  REQUIRE(
      run_anemone({"predict", "--model", model, "--controls", controls, "--out", out2}).exit_code ==
      0);
  auto rows2 = read_csv(anemone::test::read_file(out2));
  REQUIRE(rows2.size() > 2);
  CHECK(rows2[1][5] == rows[1][5]);
  CHECK(rows2[rows2.size() - 1][6] == rows[rows2.size() - 1][6]);
}

TEST_CASE("model show and export describe the network", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "d.model").string();
  REQUIRE(f.train(model, "2", {"--format", "xml"}).exit_code == 0);
  auto show = run_anemone({"model", "show", model, "--json"});
  REQUIRE(show.exit_code == 0);
  auto j = nlohmann::json::parse(show.out);
  CHECK(j["inputs"] == 3);
  CHECK(j["outputs"] == 2);
  // hidden and output layers, then the linear start's bypass (a dynamic layer and its sum)
  REQUIRE(j["layers"].size() == 4);
  CHECK(j["layers"][0]["neuron"][0]["poles"].size() == 2);
  CHECK(j["layers"][1]["bypass"] == false);
  CHECK(j["layers"][2]["bypass"] == true);
  CHECK(j["layers"][2]["neuron"][0]["poles"].size() == 4);
  CHECK(j["layers_spec"].get<std::string>().find('+') != std::string::npos);
  auto out = (f.dir / "d.json").string();
  REQUIRE(run_anemone({"model", "export", model, "--format", "json", "--out", out}).exit_code == 0);
  CHECK(nlohmann::json::parse(anemone::test::read_file(out))["parameters"] == j["parameters"]);
  // '-' is standard output; the model file itself is refused and left intact.
  auto to_stdout = run_anemone({"model", "export", model, "--out", "-"});
  REQUIRE(to_stdout.exit_code == 0);
  CHECK(nlohmann::json::parse(to_stdout.out)["parameters"] == j["parameters"]);
  const std::string before = anemone::test::read_file(model);
  auto self = run_anemone({"model", "export", model, "--out", model});
  CHECK(self.exit_code == 1);
  CHECK(self.err.find("is the model file itself") != std::string::npos);
  CHECK(anemone::test::read_file(model) == before);
}

TEST_CASE("a damaged model file is a clear error with exit code 1", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "e.model").string();
  REQUIRE(f.train(model, "1").exit_code == 0);
  auto bytes = anemone::test::read_file(model);
  anemone::test::write_file(model, bytes.substr(0, bytes.size() / 2));
  auto r = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("truncated or damaged") != std::string::npos);
}

TEST_CASE("prediction mode adapts online and reports beside the baselines", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "f.model").string();
  REQUIRE(f.train(model, "3").exit_code == 0);
  auto sim =
      run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach", "--json"});
  auto pred = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                           "--mode", "prediction", "--online-lr", "0.01", "--json"});
  INFO(pred.err);
  REQUIRE(sim.exit_code == 0);
  REQUIRE(pred.exit_code == 0);
  auto js = nlohmann::json::parse(sim.out);
  auto jp = nlohmann::json::parse(pred.out);
  CHECK(jp["mode"] == "prediction");
  // Adapting changes the outputs; the baselines do not depend on the mode.
  CHECK(jp["outputs"]["depth"]["rmse"] != js["outputs"]["depth"]["rmse"]);
  CHECK(jp["baselines"]["hold"] == js["baselines"]["hold"]);
}

TEST_CASE("the online trainer reduces the training loss pass after pass", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "g.model").string();
  auto r = run_anemone({"--db", f.db, "train", "--mission", "transit", "--rate", "10", "--hidden",
                        "4", "--epochs", "3", "--trainer", "online", "--out", model});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  // The log has one "free-run loss X" line per pass.
  std::vector<double> losses;
  std::size_t at = 0;
  while ((at = r.err.find("free-run loss ", at)) != std::string::npos) {
    at += 14;
    losses.push_back(std::stod(r.err.substr(at, r.err.find('\n', at) - at)));
  }
  REQUIRE(losses.size() == 3);
  CHECK(losses[2] < losses[0]);
  auto show = nlohmann::json::parse(run_anemone({"model", "show", model, "--json"}).out);
  CHECK(show["trainer"] == "online");
}

TEST_CASE("train --resume refuses a checkpoint trained on other data or exclusions",
          "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "moved.model").string();
  REQUIRE(f.train(model, "3").exit_code == 0);
  // The checkpoint is of the transit; resuming it on the approach is refused, naming both.
  std::vector<std::string> args = {"--db",   f.db,    "train",    "--mission", "approach",
                                   "--rate", "10",    "--hidden", "4",         "--epochs",
                                   "6",      "--out", model,      "--resume"};
  auto r = run_anemone(args);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("the checkpoint was trained on dataset") != std::string::npos);
  auto e = f.train(model, "6", {"--resume", "--exclude", "10:20"});
  CHECK(e.exit_code == 1);
  CHECK(e.err.find("--exclude") != std::string::npos);
}

// Regression (a hostile-input probe): --resume took the checkpoint's options and ignored the
// command's, so a checkpoint left by an earlier run of another architecture was continued
// silently (asked for --P 1000, trained P = 2).
TEST_CASE("train --resume refuses a checkpoint started with other options", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "options.model").string();
  REQUIRE(f.train(model, "2").exit_code == 0);
  auto r = f.train(model, "4", {"--resume", "--P", "3"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("the checkpoint was started with --P 2, this command gives --P 3") !=
        std::string::npos);
  // --epochs alone may change, and a default given explicitly is the same option.
  auto e = f.train(model, "4", {"--resume", "--P", "2"});
  INFO(e.err);
  CHECK(e.exit_code == 0);
}

TEST_CASE("a fresh train replaces an earlier run's checkpoint at its --out with its own",
          "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "fresh.model").string();
  REQUIRE(f.train(model, "2").exit_code == 0);
  REQUIRE(std::filesystem::exists(model + ".checkpoint"));
  const std::string earlier = anemone::test::read_file(model + ".checkpoint");
  // A command that fails before training (a mistyped mission) leaves the earlier run's
  // checkpoint as it was: a night's checkpoint is not lost to a typo (issue 27).
  auto typo = f.train(model, "2", {"--P", "3", "--mission", "trnasit"});
  REQUIRE(typo.exit_code != 0);
  CHECK(anemone::test::read_file(model + ".checkpoint") == earlier);
  // A run that trains writes its own over it: a later --resume continues this run.
  auto r = f.train(model, "2", {"--P", "3"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.find("replaced " + model + ".checkpoint, an earlier run's checkpoint") !=
        std::string::npos);
  CHECK(anemone::test::read_file(model + ".checkpoint") != earlier);
  CHECK(f.train(model, "3", {"--P", "3", "--resume"}).exit_code == 0);
}

TEST_CASE("train with no window longer than the warm-up writes no model", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "empty.model").string();
  // 5 s at 10 Hz: 50 samples, no more than the 50-sample warm-up.
  auto r = f.train(model, "2", {"--exclude", "transit=5:100000"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("nothing to train on: no training window is longer than the warm-up") !=
        std::string::npos);
  CHECK_FALSE(std::filesystem::exists(model));
}

// Regression (a hostile-input probe): each of these exited 0 with a model that meant nothing or
// metrics that were all NaN.
TEST_CASE(
    "train and eval refuse channel lists, exclusions and warm-ups that leave nothing "
    "meaningful",
    "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "lists.model").string();
  auto check_error = [](const anemone::test::RunResult& r, const std::string& text) {
    INFO(r.err);
    CHECK(r.exit_code != 0);
    CHECK(r.err.find(text) != std::string::npos);
  };
  check_error(f.train(model, "1", {"--inputs", "tau_N,depth", "--outputs", "depth"}),
              "'depth' is both an input and an output");
  check_error(f.train(model, "1", {"--inputs", "tau_N,tau_N"}), "--inputs names 'tau_N' twice");
  check_error(f.train(model, "1", {"--outputs", "depth,depth"}), "--outputs names 'depth' twice");
  check_error(f.train(model, "1", {"--exclude", "trnasit=0:30"}),
              "--exclude trnasit=0:30: mission 'trnasit' is not one of --mission (transit)");
  CHECK_FALSE(std::filesystem::exists(model));
  REQUIRE(f.train(model, "1").exit_code == 0);
  check_error(run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                           "--warmup", "100000"}),
              "nothing to evaluate: 0 sample(s) after the warm-up of 1e+05 s (1000000 samples)");
  check_error(run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                           "--exclude", "transit=0:10"}),
              "mission 'transit' is not one of --mission (approach)");
  // A mission named twice was read twice: twice the samples, a validation tail of copies.
  check_error(f.train((f.dir / "twice.model").string(), "1", {"--mission", "transit"}),
              "mission 'transit' is named twice");
  check_error(run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                           "--mission", "approach"}),
              "mission 'approach' is named twice");
  // Orders beyond 100: an epoch at P = 3000 ran for minutes, deaf to SIGTERM.
  check_error(f.train((f.dir / "p.model").string(), "1", {"--P", "3000"}),
              "--P and --Q must be from 0 to 100 (got 3000 and 2)");
  check_error(run_anemone({"--db", f.db, "train", "--mission", "transit", "--rate", "10",
                           "--layers", "4:2:101:tanh,2:0:0", "--init", "random", "--out",
                           (f.dir / "p.model").string()}),
              "orders must be from 0 to 100 (got P=2, Q=101)");
  // A folder as the model: said so, not a stream error.
  check_error(run_anemone({"--db", f.db, "eval", "--model", f.dir.path().string(), "--mission",
                           "approach"}),
              "is a folder, not a model file");
  CHECK_FALSE(std::filesystem::exists(f.dir / "twice.model"));
}

TEST_CASE("--exclude removes a stretch of mission time from training and evaluation",
          "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "excluded.model").string();
  auto r = f.train(model, "2", {"--exclude", "transit=10:25", "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto show = nlohmann::json::parse(run_anemone({"model", "show", model, "--json"}).out);
  CHECK(show["exclude"] == nlohmann::json::array({"transit=10:25"}));
  auto full = nlohmann::json::parse(
      run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach", "--json"}).out);
  auto part = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                           "--exclude=-inf:30", "--json"});
  INFO(part.err);
  REQUIRE(part.exit_code == 0);
  auto p = nlohmann::json::parse(part.out);
  // 60 s at 10 Hz: the first 30 s are gone, the rest is one segment.
  CHECK(p["total_samples"].get<long long>() == full["total_samples"].get<long long>() - 300);
  CHECK(p["segments"] == 1);
  auto bad = run_anemone(
      {"--db", f.db, "eval", "--model", model, "--mission", "approach", "--exclude", "30:10"});
  CHECK(bad.exit_code == 1);
  CHECK(bad.err.find("START must be before END") != std::string::npos);
}

TEST_CASE("train, eval and predict refuse a missing database instead of creating it",
          "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "a2.model").string();
  REQUIRE(f.train(model, "1").exit_code == 0);
  const auto missing = (f.dir / "campain3.db").string();
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--db", missing, "train", "--mission", "transit", "--rate", "10", "--out",
            (f.dir / "x.model").string()},
           {"--db", missing, "eval", "--model", model, "--mission", "approach"},
           {"--db", missing, "predict", "--model", model, "--mission", "approach", "--out",
            (f.dir / "x.csv").string()}}) {
    auto r = run_anemone(args);
    CHECK(r.exit_code == 1);
    CHECK(r.err.find("campain3.db") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(missing));
  }
}

TEST_CASE("predict --controls keeps the file's time_s column", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "t.model").string();
  REQUIRE(f.train(model, "1").exit_code == 0);
  auto controls = (f.dir / "timed.csv").string();
  anemone::test::write_file(controls,
                            "time_s,tau_x,tau_z,tau_N\n-141.7,1,2,0\n-141.6,1,2,0\n"
                            "-141.5,0,0,0\n");
  auto out = (f.dir / "timed_out.csv").string();
  auto r = run_anemone({"predict", "--model", model, "--controls", controls, "--out", out});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto rows = read_csv(anemone::test::read_file(out));
  REQUIRE(rows.size() == 4);
  CHECK(rows[1][1] == "-141.7");
  CHECK(rows[3][1] == "-141.5");
}

TEST_CASE(
    "model show names the training missions, datasets, rate, horizon and trainer; train "
    "names its loss and prints short durations as such",
    "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "named.model").string();
  auto r = f.train(model, "2", {"--horizon", "5", "--cv-folds", "0"});  // the tail judges
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("validation loss") != std::string::npos);
  CHECK(r.out.find(" s;") != std::string::npos);  // "0.05 s;", not "0 s;"
  CHECK(r.out.find(", 0 s;") == std::string::npos);
  auto show = run_anemone({"model", "show", model});
  REQUIRE(show.exit_code == 0);
  CHECK(show.out.find("trained on mission(s) transit (dataset(s) ") != std::string::npos);
  CHECK(show.out.find("horizon 5 s, trainer batch") != std::string::npos);
  CHECK(show.out.find("rate 10 Hz") != std::string::npos);
}

TEST_CASE("an ensemble's eval prints each member's RMSE and their spread", "[cli][model]") {
  auto& f = fixture();
  auto a = (f.dir / "e1.model").string();
  auto b = (f.dir / "e2.model").string();
  REQUIRE(f.train(a, "2").exit_code == 0);
  REQUIRE(f.train(b, "2", {"--lr", "0.01"}).exit_code == 0);
  auto r = run_anemone({"--db", f.db, "eval", "--model", a, "--model", b, "--mission", "approach",
                        "--horizon", "5"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("members' depth RMSE: ") != std::string::npos);
  CHECK(r.out.find("(spread ") != std::string::npos);
  auto j = run_anemone({"--db", f.db, "eval", "--model", a, "--model", b, "--mission", "approach",
                        "--horizon", "5", "--json"});
  REQUIRE(j.exit_code == 0);
  CHECK(nlohmann::json::parse(j.out)["members"].size() == 2);
}

TEST_CASE("eval warns when the test mission is one the model was trained on", "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "w.model").string();
  REQUIRE(f.train(model, "1").exit_code == 0);
  auto same = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "transit"});
  REQUIRE(same.exit_code == 0);
  CHECK(same.err.find("warning: the model was trained on mission 'transit'") != std::string::npos);
  auto other = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach"});
  REQUIRE(other.exit_code == 0);
  CHECK(other.err.find("warning") == std::string::npos);
}

TEST_CASE("plot draws a mission's synchronized channels to PNG, SVG and PDF", "[cli][plot]") {
  auto& f = fixture();
  REQUIRE(run_anemone({"--db", f.db, "sync", "--mission", "transit", "--rate", "10"}).exit_code ==
          0);
  const auto png = (f.dir / "transit.png").string();
  auto r = run_anemone({"--db", f.db, "plot", "--mission", "transit", "--out", png});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string bytes = anemone::test::read_file(png);
  REQUIRE(bytes.size() > 10000);
  CHECK(bytes.substr(1, 3) == "PNG");
  const auto svg = (f.dir / "transit.svg").string();
  REQUIRE(run_anemone({"--db", f.db, "plot", "--mission", "transit", "--channels", "depth,tau_x",
                       "--out", svg})
              .exit_code == 0);
  const std::string text = anemone::test::read_file(svg);
  CHECK(text.find("<svg") != std::string::npos);
  CHECK(text.find("depth") != std::string::npos);
  CHECK(text.find("heading") == std::string::npos);  // only the channels asked for
  const auto pdf = (f.dir / "transit.pdf").string();
  REQUIRE(run_anemone({"--db", f.db, "plot", "--mission", "transit", "--out", pdf}).exit_code == 0);
  CHECK(anemone::test::read_file(pdf).substr(0, 4) == "%PDF");
  auto bad = run_anemone(
      {"--db", f.db, "plot", "--mission", "transit", "--channels", "speed", "--out", png});
  CHECK(bad.exit_code == 1);
  CHECK(bad.err.find("no channel 'speed'") != std::string::npos);
  // A one-sample mission: its empty panels are said to be empty (drawn silently before).
  const std::string tiny = (f.dir / "tiny.db").string();
  REQUIRE(run_anemone({"--db", tiny, "-q", "simulate", "--plan", "transit", "--mission", "t",
                       "--duration", "0.02"})
              .exit_code == 0);
  auto one = run_anemone(
      {"--db", tiny, "plot", "--mission", "t", "--raw", "--out", (f.dir / "tiny.png").string()});
  CHECK(one.exit_code == 0);
  CHECK(one.err.find("plot: warning: panel 'state.depth' has 1 finite sample(s)") !=
        std::string::npos);
  CHECK(bad.err.find("warning") == std::string::npos);
}

TEST_CASE("train --seeds writes one ensemble file that eval, predict and model show read",
          "[cli][model]") {
  auto& f = fixture();
  const std::vector<std::string> base = {"--db",   f.db,       "train",    "--mission",  "transit",
                                         "--rate", "10",       "--hidden", "4",          "--epochs",
                                         "3",      "--window", "200",      "--patience", "0"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return run_anemone(args);
  };
  const auto ensemble = (f.dir / "seeds.model").string();
  const auto one = (f.dir / "seed7.model").string(), two = (f.dir / "seed8.model").string();
  auto r = with({"--seeds", "7-8", "--out", ensemble, "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(nlohmann::json::parse(r.out)["members"].size() == 2);
  REQUIRE(with({"--seed", "7", "--out", one}).exit_code == 0);
  REQUIRE(with({"--seed", "8", "--out", two}).exit_code == 0);

  // The file's members are the two single-seed models: the same evaluation, number for number.
  auto eval = [&](std::vector<std::string> models) {
    std::vector<std::string> args = {"--db",     f.db,        "eval", "--mission",
                                     "approach", "--horizon", "5",    "--json"};
    for (const auto& m : models) {
      args.push_back("--model");
      args.push_back(m);
    }
    auto e = run_anemone(args);
    INFO(e.err);
    REQUIRE(e.exit_code == 0);
    auto j = nlohmann::json::parse(e.out);
    j.erase("models");
    j.erase("model");
    return j;
  };
  const auto from_file = eval({ensemble});
  CHECK(from_file["members"].size() == 2);
  CHECK(from_file == eval({one, two}));

  auto show = run_anemone({"model", "show", ensemble});
  REQUIRE(show.exit_code == 0);
  CHECK(show.out.find("an ensemble of 2 models") != std::string::npos);
  CHECK(show.out.find("member 2 of 2 (seed 8)") != std::string::npos);
  auto predict = run_anemone({"--db", f.db, "predict", "--model", ensemble, "--mission", "approach",
                              "--out", (f.dir / "ens_pred.csv").string()});
  CHECK(predict.exit_code == 0);

  // A truncated ensemble names the damaged member; --seeds and --seed together are refused.
  std::string bytes = anemone::test::read_file(ensemble);
  anemone::test::write_file((f.dir / "cut.model").string(), bytes.substr(0, bytes.size() - 10));
  auto cut = run_anemone({"model", "show", (f.dir / "cut.model").string()});
  CHECK(cut.exit_code == 1);
  CHECK(cut.err.find("member 2 of 2") != std::string::npos);
  auto both = with({"--seeds", "1-2", "--seed", "3", "--out", (f.dir / "x.model").string()});
  CHECK(both.exit_code != 0);
  CHECK(both.err.find("either --seed or --seeds") != std::string::npos);
}

TEST_CASE("eval --predictor disturbance says so, writes the estimate, and needs a finite horizon",
          "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "dist.model").string();
  REQUIRE(f.train(model, "2").exit_code == 0);
  const auto csv = (f.dir / "dist.csv").string();
  auto r =
      run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach", "--horizon",
                   "2", "--predictor", "disturbance", "--past", "4", "--export-predictions", csv});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("predictor disturbance: each window holds the model's error rate over the "
                   "past 4 s") != std::string::npos);
  const std::string text = anemone::test::read_file(csv);
  CHECK(text.rfind("segment,time_s,warmup,depth,depth_model,depth_disturbance,heading,", 0) == 0);
  auto inf = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                          "--predictor", "disturbance"});
  CHECK(inf.exit_code == 1);
  CHECK(inf.err.find("give a finite --horizon") != std::string::npos);
}

TEST_CASE(
    "eval --predictor input-disturbance says so, writes the estimate per input, and needs "
    "simulation mode",
    "[cli][model]") {
  auto& f = fixture();
  auto model = (f.dir / "input_dist.model").string();
  REQUIRE(f.train(model, "2").exit_code == 0);
  const auto csv = (f.dir / "input_dist.csv").string();
  auto r = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                        "--horizon", "2", "--predictor", "input-disturbance", "--past", "4",
                        "--export-predictions", csv, "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["predictor"] == "input-disturbance");
  CHECK(j["past_s"] == 4.0);
  const std::string text = anemone::test::read_file(csv);
  const std::string header = text.substr(0, text.find('\n'));
  CHECK(header ==
        "segment,time_s,warmup,depth,depth_model,heading,heading_model,tau_x_disturbance,"
        "tau_z_disturbance,tau_N_disturbance");
  // The anchored windows differ from the input-disturbance ones (c is fitted, not zero).
  auto anchored = run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach",
                               "--horizon", "2", "--json"});
  REQUIRE(anchored.exit_code == 0);
  CHECK(nlohmann::json::parse(anchored.out)["outputs"]["depth"]["rmse"] !=
        j["outputs"]["depth"]["rmse"]);
  auto online =
      run_anemone({"--db", f.db, "eval", "--model", model, "--mission", "approach", "--horizon",
                   "2", "--predictor", "input-disturbance", "--mode", "prediction"});
  CHECK(online.exit_code == 1);
  CHECK(online.err.find("needs --mode simulation") != std::string::npos);
}
