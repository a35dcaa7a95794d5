// sweep merge and retrain through the real binary and real databases: merging brings in what is
// missing, twice changes nothing, and refuses other kernel builds and other data; retrain makes a
// sweep linked to its parent whose models start from the parent's and end no worse than them on
// the new mission's training data, by the validation-tail loss the trainer keeps its epoch on.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>

#include "support.hpp"
#include "sweep_support.hpp"

using anemone::test::metrics_by_key;
using anemone::test::run_anemone;
using anemone::test::run_json;
using anemone::test::run_program;
using anemone::test::sweep_results;

namespace {

// A fast spec on the committed sample missions; `extra` is appended.
std::string spec_text(const std::string& extra, int epochs = 5) {
  const std::string missions = (anemone::test::source_dir() / "sample_missions").string();
  return R"(name = "fast"
[data]
missions = ["transit", "approach"]
rate = 10
[[data.import]]
mission = "transit"
mapping = ")" +
         missions + R"(/mappings/sample_rov.toml"
dir = ")" +
         missions + R"(/transit"
[[data.import]]
mission = "approach"
mapping = ")" +
         missions + R"(/mappings/sample_rov.toml"
dir = ")" +
         missions + R"(/approach"
[train]
horizon = 5
window = 200
patience = 0
epochs = )" +
         std::to_string(epochs) + R"(
[grid]
hidden = ["2", "4"]
[eval]
horizons = [5]
[cv]
scheme = "train_test"
train = ["transit"]
test = ["approach"]
)" + extra;
}

// Every table's rows, as text: what "changes nothing" compares.
std::string dump(const std::filesystem::path& db) {
  auto r = run_program({"sqlite3", db.string(), ".dump"});
  REQUIRE(r.exit_code == 0);
  return r.out;
}

}  // namespace

TEST_CASE("sweep merge adds what is missing, skips what is here, and merging twice changes nothing",
          "[cli][sweep][merge]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "a.toml", spec_text("seeds = [1, 2]\n"));
  anemone::test::write_file(dir / "b.toml", spec_text("seeds = [1, 2, 3]\n"));
  const auto a = dir / "a.db", b = dir / "b.db";
  const auto ra =
      run_json({"--db", a.string(), "sweep", "run", (dir / "a.toml").string(), "--json"});
  const auto rb =
      run_json({"--db", b.string(), "sweep", "run", (dir / "b.toml").string(), "--json"});
  const std::string b_id = rb["sweep_id"];

  const auto m = run_json({"--db", a.string(), "sweep", "merge", b.string(), "--json"});
  CHECK(m["added"] == 2);    // the seed-3 trials
  CHECK(m["skipped"] == 4);  // seeds 1 and 2: already done here
  CHECK(m["refused"] == 0);
  REQUIRE(m["sources"][0]["sweeps"].size() == 1);
  CHECK(m["sources"][0]["sweeps"][0]["new"] == true);
  // The merged sweep has B's results, and A's own sweep is untouched.
  CHECK(metrics_by_key(sweep_results(a, b_id)) == metrics_by_key(sweep_results(b, b_id)));
  CHECK(sweep_results(a, b_id)["state"] == "finished");
  CHECK(metrics_by_key(sweep_results(a, ra["sweep_id"])).size() == 4);

  const std::string before = dump(a);
  const auto again = run_json({"--db", a.string(), "sweep", "merge", b.string(), "--json"});
  CHECK(again["added"] == 0);
  CHECK(again["skipped"] == 6);
  CHECK(again["refused"] == 0);
  CHECK(dump(a) == before);

  // Text: a summary line per sweep and the totals.
  auto text = run_anemone({"--db", a.string(), "sweep", "merge", b.string()});
  REQUIRE(text.exit_code == 0);
  CHECK(text.out.find("0 added, 6 skipped, 0 refused") != std::string::npos);
  // The source is opened read-only and never written.
  const std::string b_before = dump(b);
  run_json({"--db", b.string(), "sweep", "merge", a.string(), "--json"});
  CHECK(dump(b) != b_before);  // (b took a's sweep: merging works both ways)
  CHECK(run_json({"--db", a.string(), "sweep", "merge", b.string(), "--json"})["added"] == 0);
}

TEST_CASE("sweep merge refuses trials of other data and of another kernel build, naming why",
          "[cli][sweep][merge]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "a.toml", spec_text(""));
  const auto a = dir / "a.db";
  run_json({"--db", a.string(), "sweep", "run", (dir / "a.toml").string(), "--json"});

  // The same spec over another transit (the simulator with another seed): other datasets.
  const auto d = dir / "d.db";
  auto sim = run_anemone(
      {"--db", d.string(), "simulate", "--plan", "transit", "--seed", "9", "--mission", "transit"});
  INFO(sim.err);
  REQUIRE(sim.exit_code == 0);
  run_json({"--db", d.string(), "sweep", "run", (dir / "a.toml").string(), "--json"});
  const auto md = run_json({"--db", a.string(), "sweep", "merge", d.string(), "--json"});
  CHECK(md["added"] == 0);
  CHECK(md["refused"] == 2);
  const std::string why = md["sources"][0]["sweeps"][0]["reasons"][0];
  CHECK(why.find("other data") != std::string::npos);
  CHECK(why.find("transit") != std::string::npos);

  const std::string build = sweep_results(a)["trials"][0]["kernels"];
  if (build != "avx512") {
    SUCCEED("this CPU runs the generic build only: the kernel refusal cannot be provoked");
    return;
  }
  // The same sweep computed with the portable build: the same id, other rounding.
  const auto g = dir / "g.db";
  ::setenv("ANEMONE_SIMD", "generic", 1);
  auto rg = run_anemone({"--db", g.string(), "sweep", "run", (dir / "a.toml").string(), "--json"});
  ::unsetenv("ANEMONE_SIMD");
  REQUIRE(rg.exit_code == 0);
  // A database with the avx512 sweep registered but nothing done yet refuses the generic trials.
  const auto f = dir / "f.db";
  run_json({"--db", f.string(), "sweep", "run", (dir / "a.toml").string(), "--json"});
  auto wipe = run_program({"sqlite3", f.string(),
                           "UPDATE trials SET state = 'pending', result = NULL, model = NULL, "
                           "kernels = ''; UPDATE sweeps SET state = 'active'"});
  REQUIRE(wipe.exit_code == 0);
  const auto mf = run_json({"--db", f.string(), "sweep", "merge", g.string(), "--json"});
  CHECK(mf["added"] == 0);
  CHECK(mf["refused"] == 2);
  const std::string kernel_why = mf["sources"][0]["sweeps"][0]["reasons"][0];
  CHECK(kernel_why.find("generic") != std::string::npos);
  CHECK(kernel_why.find("avx512") != std::string::npos);
}

TEST_CASE(
    "retrain makes a sweep linked to its parent whose trials start from the parent's models of "
    "the same configuration and seed and end no worse on the new mission's validation tail",
    "[cli][sweep][retrain]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "p.toml", spec_text("seeds = [1, 2]\n", 200));
  const auto db = dir / "a.db";
  const auto parent = run_json(
      {"--db", db.string(), "sweep", "run", (dir / "p.toml").string(), "--workers", "2", "--json"});
  const std::string parent_id = parent["sweep_id"];
  // The new field trial: the simulator's transit with other disturbances.
  auto sim = run_anemone(
      {"--db", db.string(), "simulate", "--plan", "transit", "--seed", "5", "--mission", "field"});
  INFO(sim.err);
  REQUIRE(sim.exit_code == 0);

  const auto r = run_json({"--db", db.string(), "retrain", parent_id, "--mission", "field", "--top",
                           "1", "--workers", "2", "--json"});
  CHECK(r["parent"] == parent_id);
  CHECK(r["done"] == 2);  // 1 configuration x 1 fold x 2 seeds
  const std::string child_id = r["sweep_id"];
  CHECK(child_id != parent_id);
  const auto child = sweep_results(db, child_id);
  CHECK(child["parent"] == parent_id);
  auto text = run_anemone({"--db", db.string(), "sweep", "results", child_id});
  CHECK(text.out.find("retrained from sweep " + parent_id) != std::string::npos);

  // The best configuration of the parent is the one retrained.
  const auto p = sweep_results(db, parent_id);
  CHECK(child["ranking"][0]["configuration"] == p["ranking"][0]["configuration"]);

  int improved = 0;  // trials whose kept epoch beat the parent's model
  for (const auto& t : child["trials"]) {
    REQUIRE(t["state"] == "done");
    const std::string cmd = t["train_command"];
    REQUIRE(cmd.rfind("anemone sweep export-model --trial ", 0) == 0);
    const std::string init_key = cmd.substr(35, 64);
    const auto parent_model = dir / ("parent_" + t["key"].get<std::string>() + ".model");
    const auto child_model = dir / ("child_" + t["key"].get<std::string>() + ".model");
    for (const auto& [key, out] :
         {std::pair{init_key, parent_model}, std::pair{t["key"].get<std::string>(), child_model}}) {
      auto ex = run_anemone(
          {"--db", db.string(), "sweep", "export-model", "--trial", key, "--out", out.string()});
      INFO(ex.err);
      REQUIRE(ex.exit_code == 0);
    }
    // The parent model is one of the parent sweep's trials with the same seed.
    bool found = false;
    for (const auto& pt : p["trials"]) {
      if (pt["key"] == init_key) found = pt["seed"] == t["seed"];
    }
    CHECK(found);
    // At least as good on the new mission's training data, by the figure the trainer keeps its
    // epoch on: the validation tail of the training data (the last val-fraction, here field's
    // end), scored with the trainer's loss in the parent's normalization (which the warm start
    // takes). The start is epoch 0 of the retraining, so the kept model's loss there is never
    // above the parent's; equal exactly when no epoch beat the start (best_epoch 0).
    auto trainer_loss = [&](const std::filesystem::path& model) {
      const auto e = run_json({"--db", db.string(), "eval", "--model", model.string(), "--mission",
                               "field", "--trainer-loss", "--json"});
      CHECK(e["outputs"]["depth"]["nrmse"].is_number());
      REQUIRE(e["trainer_loss"]["selects_on"] == "validation");
      REQUIRE(e["trainer_loss"]["validation"].is_number());
      return e["trainer_loss"]["validation"].get<double>();
    };
    const double parent_loss = trainer_loss(parent_model);
    const double child_loss = trainer_loss(child_model);
    const auto shown =
        run_json({"--db", db.string(), "model", "show", child_model.string(), "--json"});
    const int best_epoch = shown["training"]["best_epoch"];
    INFO("seed " << t["seed"] << ": parent " << parent_loss << ", retrained " << child_loss
                 << ", best epoch " << best_epoch);
    // eval's figure is the trainer's own (the same data, split and evaluator): bit for bit the
    // loss the retraining selected its epoch on.
    CHECK(child_loss == shown["training"]["best_loss"].get<double>());
    CHECK(child_loss <= parent_loss);
    if (best_epoch == 0) {
      CHECK(child_loss == parent_loss);
    } else {
      CHECK(child_loss < parent_loss);
      ++improved;
    }
    // (Not claimed: the whole new mission at the sweep's 5 s horizon, where with the
    // linear-start defaults the best-by-validation model can score worse than its parent.)
  }
  // The retraining did something: on this data some seed's kept epoch beat its start.
  CHECK(improved > 0);
  auto missing = run_anemone({"--db", db.string(), "retrain", "nonexistent", "--mission", "field"});
  CHECK(missing.exit_code == 1);
  CHECK(missing.err.find("no sweep 'nonexistent'") != std::string::npos);
}

TEST_CASE("a mission renamed after its sweep still reaches the sweep's report and retrain",
          "[cli][sweep][retrain]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "p.toml", spec_text(""));
  const auto db = dir / "a.db";
  const auto parent =
      run_json({"--db", db.string(), "sweep", "run", (dir / "p.toml").string(), "--json"});
  const std::string parent_id = parent["sweep_id"];
  const std::string renamed = "approach 2026-12-20 (pool)";
  REQUIRE(run_anemone({"--db", db.string(), "missions", "rename", "approach", renamed}).exit_code ==
          0);
  // Another mission now has the old name: the sweep's dataset, not the name, finds the data.
  REQUIRE(run_anemone({"--db", db.string(), "-q", "simulate", "--plan", "transit", "--seed", "7",
                       "--mission", "approach"})
              .exit_code == 0);
  const auto report_dir = dir / "report";
  auto rep = run_anemone(
      {"--db", db.string(), "report", parent_id, "--out", report_dir.string(), "--format", "md"});
  INFO(rep.err);
  REQUIRE(rep.exit_code == 0);
  const std::string md = anemone::test::read_file(report_dir / "report.md");
  CHECK(md.find("approach (now " + renamed + ")") != std::string::npos);

  REQUIRE(run_anemone({"--db", db.string(), "-q", "simulate", "--plan", "transit", "--seed", "5",
                       "--mission", "field"})
              .exit_code == 0);
  const auto r = run_json(
      {"--db", db.string(), "retrain", parent_id, "--mission", "field", "--top", "1", "--json"});
  CHECK(r["done"] == 1);
  // The retrain holds the parent's test mission out under its name now.
  const std::string child_id = r["sweep_id"];
  auto q = run_program(
      {"sqlite3", db.string(), "SELECT datasets FROM sweeps WHERE id = '" + child_id + "'"});
  REQUIRE(q.exit_code == 0);
  const auto datasets = nlohmann::json::parse(q.out);
  INFO(datasets.dump());
  CHECK(datasets.contains(renamed));
  CHECK(datasets.contains("field"));
  CHECK(!datasets.contains("approach"));
}

TEST_CASE("the report of an unfinished sweep says so in its title and on stderr", "[cli][sweep]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "p.toml", spec_text(""));
  const auto db = dir / "a.db";
  run_json({"--db", db.string(), "sweep", "run", (dir / "p.toml").string(), "--json"});
  // One of the two trials back to pending, as a sweep still running (or stopped) has them.
  auto q = run_program({"sqlite3", db.string(),
                        "UPDATE trials SET state = 'pending', result = NULL, model = NULL "
                        "WHERE key = (SELECT key FROM trials ORDER BY key LIMIT 1)"});
  INFO(q.err);
  REQUIRE(q.exit_code == 0);
  const auto out = dir / "report";
  auto rep = run_anemone({"--db", db.string(), "report", "--out", out.string(), "--format", "md"});
  INFO(rep.err);
  REQUIRE(rep.exit_code == 0);
  CHECK(rep.err.find("warning: the sweep is not finished (1 trials pending or running)") !=
        std::string::npos);
  CHECK(anemone::test::read_file(out / "report.md").find("(unfinished: 1 of 2 trials done)") !=
        std::string::npos);
}
