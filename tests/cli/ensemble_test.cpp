// Ensembles on the command line: eval and predict with several --model average the models'
// outputs in physical units; one model behaves as before.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "support.hpp"

using anemone::test::run_anemone;

namespace {

using Csv = std::vector<std::vector<std::string>>;

// Two short simulated missions and a few small models, shared by the tests of this file.
struct Fixture {
  anemone::test::TempDir dir;
  std::string db = (dir / "m.db").string();
  std::string a = (dir / "a.model").string();  // transit, seed 5
  std::string b = (dir / "b.model").string();  // transit, seed 6
  std::string c = (dir / "c.model").string();  // approach, seed 7 (other baselines)
  Fixture() {
    for (const char* plan : {"transit", "approach"}) {
      auto r = run_anemone({"--db", db, "simulate", "--plan", plan, "--mission", plan, "--duration",
                            "60", "--seed", "3"});
      REQUIRE(r.exit_code == 0);
    }
    REQUIRE(train(a, "transit", "5").exit_code == 0);
    REQUIRE(train(b, "transit", "6").exit_code == 0);
    REQUIRE(train(c, "approach", "7").exit_code == 0);
  }
  anemone::test::RunResult train(const std::string& out, const std::string& mission,
                                 const std::string& seed,
                                 std::vector<std::string> extra = {}) const {
    std::vector<std::string> args = {"--db", db, "train", "--mission", mission, "--hidden", "4",
                                     "--epochs", "4", "--window", "200", "--out", out, "--seed",
                                     seed, "--patience", "0",
                                     // random starts: seeds that give visibly different members
                                     // (the linear start is the same for every seed)
                                     "--init", "random"};
    // --rate 10 unless the caller gives its own.
    bool has_rate = false;
    for (const auto& e : extra) has_rate = has_rate || e == "--rate";
    if (!has_rate) extra.insert(extra.begin(), {"--rate", "10"});
    args.insert(args.end(), extra.begin(), extra.end());
    return run_anemone(args);
  }
  // eval on `mission` with the given models, --json and --export-predictions; returns the JSON
  // and fills `csv` with the predictions file's rows.
  nlohmann::json eval(const std::vector<std::string>& models, const std::string& csv_name, Csv& csv,
                      std::vector<std::string> extra = {}) const {
    std::vector<std::string> args = {"--db", db, "eval", "--mission", "approach", "--json"};
    for (const auto& m : models) args.insert(args.end(), {"--model", m});
    auto path = (dir / csv_name).string();
    args.insert(args.end(), {"--export-predictions", path});
    args.insert(args.end(), extra.begin(), extra.end());
    auto r = run_anemone(args);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    csv = read_csv(anemone::test::read_file(path));
    return nlohmann::json::parse(r.out);
  }
  static Csv read_csv(const std::string& text) {
    Csv rows;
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
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

std::size_t column(const Csv& csv, const std::string& name) {
  for (std::size_t i = 0; i < csv.at(0).size(); ++i) {
    if (csv[0][i] == name) return i;
  }
  FAIL("no column " << name);
  return 0;
}

// Every row of `mean` holds, in the named columns, (a + b) / 2 of the same rows of `a` and `b`
// exactly (the files carry round-tripping numbers); the other columns are identical.
void check_mean_of_two(const Csv& mean, const Csv& a, const Csv& b,
                       const std::vector<std::string>& model_columns) {
  REQUIRE(mean.size() == a.size());
  REQUIRE(mean.size() == b.size());
  REQUIRE(mean[0] == a[0]);
  std::vector<std::size_t> cols;
  for (const auto& name : model_columns) cols.push_back(column(mean, name));
  long differing_members = 0;
  for (std::size_t r = 1; r < mean.size(); ++r) {
    for (std::size_t i = 0; i < mean[r].size(); ++i) {
      bool is_model = std::find(cols.begin(), cols.end(), i) != cols.end();
      if (!is_model) {
        REQUIRE(mean[r][i] == a[r][i]);
        continue;
      }
      double va = std::stod(a[r][i]), vb = std::stod(b[r][i]);
      if (va != vb) ++differing_members;
      INFO("row " << r << " column " << mean[0][i]);
      REQUIRE(std::stod(mean[r][i]) == (va + vb) / 2);
    }
  }
  // The members really differ, so the mean is not trivially one of them.
  CHECK(differing_members > 0);
}

}  // namespace

TEST_CASE("eval with one model reports what the single-model path reports, bit for bit",
          "[cli][ensemble]") {
  auto& f = fixture();
  Csv one, twice;
  auto j1 = f.eval({f.a}, "one.csv", one);
  // The same model twice: (y + y) / 2 == y exactly, so the ensemble must match the single model.
  auto j2 = f.eval({f.a, f.a}, "twice.csv", twice);
  CHECK(j1["models"] == nlohmann::json::array({f.a}));
  CHECK(j1["model"] == f.a);
  CHECK(j2["models"] == nlohmann::json::array({f.a, f.a}));
  CHECK(j1["outputs"] == j2["outputs"]);
  CHECK(j1["baselines"] == j2["baselines"]);
  CHECK(one == twice);
  // The single-model free run is the one `predict` writes for the same mission.
  auto out = (f.dir / "one_predict.csv").string();
  REQUIRE(
      run_anemone({"--db", f.db, "predict", "--model", f.a, "--mission", "approach", "--out", out})
          .exit_code == 0);
  auto p = Fixture::read_csv(anemone::test::read_file(out));
  REQUIRE(p.size() == one.size());
  for (std::size_t r = 1; r < p.size(); ++r) {
    REQUIRE(p[r][column(p, "depth_model")] == one[r][column(one, "depth_model")]);
    REQUIRE(p[r][column(p, "heading_model")] == one[r][column(one, "heading_model")]);
  }
}

TEST_CASE("eval with two models exports the mean of their outputs and measures it",
          "[cli][ensemble]") {
  auto& f = fixture();
  Csv a, b, mean;
  f.eval({f.a}, "a.csv", a);
  f.eval({f.b}, "b.csv", b);
  auto j = f.eval({f.a, f.b}, "ab.csv", mean);
  REQUIRE(mean[0] == std::vector<std::string>{"segment", "time_s", "warmup", "depth", "depth_model",
                                              "heading", "heading_model"});
  check_mean_of_two(mean, a, b, {"depth_model", "heading_model"});
  CHECK(j["models"] == nlohmann::json::array({f.a, f.b}));
  // The reported RMSE is the ensemble's, recomputed from its CSV.
  double sum = 0;
  long n = 0;
  for (std::size_t r = 1; r < mean.size(); ++r) {
    if (mean[r][2] == "1") continue;
    double e = std::stod(mean[r][3]) - std::stod(mean[r][4]);
    sum += e * e;
    ++n;
  }
  CHECK(n == j["samples"].get<long>());
  CHECK(std::sqrt(sum / static_cast<double>(n)) ==
        Approx(j["outputs"]["depth"]["rmse"].get<double>()).epsilon(1e-12));
}

TEST_CASE("an anchored horizon applied to the ensemble equals the mean of the anchored members",
          "[cli][ensemble]") {
  auto& f = fixture();
  Csv a, b, mean;
  f.eval({f.a}, "a5.csv", a, {"--horizon", "5"});
  f.eval({f.b}, "b5.csv", b, {"--horizon", "5"});
  f.eval({f.a, f.b}, "ab5.csv", mean, {"--horizon", "5"});
  REQUIRE(mean.size() == a.size());
  std::size_t col = column(mean, "depth_model");
  for (std::size_t r = 1; r < mean.size(); ++r) {
    double expected = (std::stod(a[r][col]) + std::stod(b[r][col])) / 2;
    // Anchoring is additive, so the two orders agree up to rounding of a few additions.
    REQUIRE(std::stod(mean[r][col]) == Approx(expected).epsilon(0).margin(1e-12));
  }
}

TEST_CASE("the baselines of an ensemble are the first model's", "[cli][ensemble]") {
  auto& f = fixture();
  Csv ignored;
  auto ja = f.eval({f.a}, "ba.csv", ignored);
  auto jc = f.eval({f.c}, "bc.csv", ignored);
  // a and c were trained on different missions: their stored baselines differ.
  REQUIRE(ja["baselines"]["training_mean"] != jc["baselines"]["training_mean"]);
  CHECK(f.eval({f.a, f.c}, "bac.csv", ignored)["baselines"] == ja["baselines"]);
  CHECK(f.eval({f.c, f.a}, "bca.csv", ignored)["baselines"] == jc["baselines"]);
}

TEST_CASE("prediction mode adapts each model on its own and averages the outputs",
          "[cli][ensemble]") {
  auto& f = fixture();
  std::vector<std::string> mode = {"--mode", "prediction", "--online-lr", "0.01"};
  Csv a, b, mean, frozen;
  f.eval({f.a}, "pa.csv", a, mode);
  f.eval({f.b}, "pb.csv", b, mode);
  auto j = f.eval({f.a, f.b}, "pab.csv", mean, mode);
  CHECK(j["mode"] == "prediction");
  check_mean_of_two(mean, a, b, {"depth_model", "heading_model"});
  // Adapting changed the outputs: the ensemble is not the frozen one.
  f.eval({f.a, f.b}, "sab.csv", frozen);
  CHECK(frozen != mean);
}

TEST_CASE("predict with two models writes the mean of their simulated outputs", "[cli][ensemble]") {
  auto& f = fixture();
  auto run = [&](const std::vector<std::string>& models, const std::string& name) {
    std::vector<std::string> args = {"--db", f.db, "predict", "--mission", "approach"};
    for (const auto& m : models) args.insert(args.end(), {"--model", m});
    auto out = (f.dir / name).string();
    args.insert(args.end(), {"--out", out});
    auto r = run_anemone(args);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    return Fixture::read_csv(anemone::test::read_file(out));
  };
  auto a = run({f.a}, "sa.csv");
  auto b = run({f.b}, "sb.csv");
  auto mean = run({f.a, f.b}, "sab_predict.csv");
  REQUIRE(mean[0] == std::vector<std::string>{"segment", "time_s", "tau_x", "tau_z", "tau_N",
                                              "depth_model", "heading_model"});
  check_mean_of_two(mean, a, b, {"depth_model", "heading_model"});
}

TEST_CASE("models with other channels or dataset settings cannot form an ensemble",
          "[cli][ensemble]") {
  auto& f = fixture();
  auto depth_only = (f.dir / "depth_only.model").string();
  auto r = f.train(depth_only, "transit", "5", {"--outputs", "depth"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto slow = (f.dir / "slow.model").string();
  REQUIRE(f.train(slow, "transit", "5", {"--rate", "5"}).exit_code == 0);

  auto e = run_anemone(
      {"--db", f.db, "eval", "--model", f.a, "--model", depth_only, "--mission", "approach"});
  CHECK(e.exit_code == 1);
  CHECK(e.err.find(depth_only) != std::string::npos);
  CHECK(e.err.find("in its outputs: 'depth' against 'depth,heading'") != std::string::npos);
  CHECK(e.out.empty());

  auto rate =
      run_anemone({"--db", f.db, "eval", "--model", f.a, "--model", slow, "--mission", "approach"});
  CHECK(rate.exit_code == 1);
  CHECK(rate.err.find("in its rate (Hz): 5 against 10") != std::string::npos);

  auto out = (f.dir / "never.csv").string();
  auto p = run_anemone({"--db", f.db, "predict", "--model", f.a, "--model", depth_only, "--mission",
                        "approach", "--out", out});
  CHECK(p.exit_code == 1);
  CHECK(p.err.find("outputs") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(out));
}
