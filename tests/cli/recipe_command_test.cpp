// train --recipe (docs/engine.md, "Recipes") through the real binary on a short simulated
// mission: the choice auto makes and where it is recorded, and when it is not made.
#include <filesystem>
#include <string>
#include <vector>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "support.hpp"

using anemone::test::run_anemone;

namespace {

struct Fixture {
  anemone::test::TempDir dir;
  std::string db = (dir / "recipe.db").string();
  Fixture() {
    auto r = run_anemone({"--db", db, "-q", "simulate", "--plan", "transit", "--mission", "m",
                          "--duration", "40", "--seed", "3"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
  }
  // train on the depth channel alone (a single-output system), with `extra` options.
  anemone::test::RunResult train(const std::string& out, std::vector<std::string> extra,
                                 bool quiet = true) const {
    std::vector<std::string> args = {"--db",     db,      "train",     "--mission", "m",
                                     "--inputs", "tau_z", "--outputs", "depth",     "--rate",
                                     "10",       "--out", out,         "--json"};
    if (quiet) args.insert(args.begin() + 2, "-q");
    args.insert(args.end(), extra.begin(), extra.end());
    return run_anemone(args);
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

}  // namespace

TEST_CASE("train with its defaults chooses a recipe by cross-validation and records why",
          "[cli][model][recipe]") {
  auto& f = fixture();
  const std::string model = (f.dir / "auto.model").string();
  auto r = f.train(model, {}, false);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Catch::Contains("choosing the recipe (linear, poles or deep)") &&
                        Catch::Contains("recipe deep, fold 3/3: held-out error"));
  const auto j = nlohmann::json::parse(r.out);
  REQUIRE(j.contains("recipe"));
  const auto& recipe = j["recipe"];
  CHECK(recipe["selected"] == true);
  CHECK(recipe["folds"] == 3);
  const std::string chosen = recipe["chosen"];
  double lowest = 1e300;
  std::string argmin;
  for (const char* name : {"linear", "poles", "deep"}) {
    INFO(name);
    REQUIRE(recipe["scores"].contains(name));
    const auto& s = recipe["scores"][name];
    REQUIRE(s["folds"].size() == 3);
    if (s["mean"].get<double>() < lowest) {
      lowest = s["mean"].get<double>();
      argmin = name;
    }
  }
  CHECK(chosen == argmin);  // the lowest mean (a tie keeps the earlier: strict < above)
  // The model is the chosen recipe's: model show says so, in text and JSON.
  auto show = run_anemone({"model", "show", model, "--json"});
  REQUIRE(show.exit_code == 0);
  CHECK(nlohmann::json::parse(show.out)["recipe"] == recipe);
  show = run_anemone({"model", "show", model});
  CHECK_THAT(show.out, Catch::Contains("chosen by cross-validation: recipe " + chosen) &&
                           Catch::Contains("3 folds by block") &&
                           Catch::Contains("deep per fold: "));
  const std::string layers =
      nlohmann::json::parse(run_anemone({"model", "show", model, "--json"}).out)["layers_spec"];
  if (chosen == "deep") {
    CHECK(layers == "16:2:2:tanh,16:2:2:tanh,1:2:2:tanh,1:0:0:identity");
  } else {
    CHECK_THAT(layers, Catch::Contains("+"));  // the linear start's bypass
  }
}

TEST_CASE("a recipe is not chosen when the command gives the model or a horizon",
          "[cli][model][recipe]") {
  auto& f = fixture();
  const std::string model = (f.dir / "given.model").string();
  // The recipe, the model or a horizon given: nothing is chosen.
  for (const std::vector<std::string>& extra : {std::vector<std::string>{"--recipe", "linear"},
                                                {"--recipe", "layers"},
                                                {"--hidden", "4"},
                                                {"--horizon", "5", "--linear-outputs", "all"},
                                                {"--epochs", "5", "--init", "random"}}) {
    INFO(extra[0] << " " << extra[1]);
    auto r = f.train(model, extra);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK_FALSE(nlohmann::json::parse(r.out).contains("recipe"));
  }
  // --linear-outputs auto beside them: each output's start is chosen instead.
  for (const std::vector<std::string>& extra :
       {std::vector<std::string>{"--hidden", "4", "--linear-outputs", "auto"},
        {"--horizon", "5", "--linear-outputs", "auto"},
        {"--epochs", "5", "--linear-outputs", "auto"}}) {
    INFO(extra[0]);
    auto r = f.train(model, extra);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto j = nlohmann::json::parse(r.out);
    REQUIRE(j.contains("recipe"));
    CHECK(j["recipe"]["choice"] == "start");
    CHECK(j["recipe"]["scores"].size() == 2);
  }
  // --recipe deep: its network, options beside it winning; --hidden beside it refused.
  auto r = f.train(model, {"--recipe", "deep", "--epochs", "5"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK_FALSE(j.contains("recipe"));
  CHECK(j["epochs_run"].get<int>() <= 5);
  const auto shown = nlohmann::json::parse(run_anemone({"model", "show", model, "--json"}).out);
  CHECK(shown["layers_spec"] == "16:2:2:tanh,16:2:2:tanh,1:2:2:tanh,1:0:0:identity");
  r = f.train((f.dir / "refused.model").string(), {"--recipe", "deep", "--hidden", "8"});
  CHECK(r.exit_code != 0);
  CHECK_THAT(r.err, Catch::Contains("--recipe deep sets --layers"));
  CHECK_FALSE(std::filesystem::exists(f.dir / "refused.model"));
  // --recipe layers: no output starts from the linear model, and model show says so.
  r = f.train(model, {"--recipe", "layers", "--epochs", "3"});
  REQUIRE(r.exit_code == 0);
  auto layers = run_anemone({"model", "show", model, "--json"});
  CHECK(nlohmann::json::parse(layers.out)["linear_outputs"] == nlohmann::json::array());
  layers = run_anemone({"model", "show", model});
  CHECK_THAT(layers.out, Catch::Contains("linear start for: none"));
  r = f.train((f.dir / "refused.model").string(), {"--linear-outputs", "heading"});
  CHECK(r.exit_code != 0);
  CHECK_THAT(r.err, Catch::Contains("'heading' is not one of --outputs (depth)"));
  CHECK_FALSE(std::filesystem::exists(f.dir / "refused.model"));
}

TEST_CASE(
    "a warm start without architecture options trains the network of the model it starts from",
    "[cli][model][recipe]") {
  auto& f = fixture();
  auto layers_of = [](const std::string& model) {
    auto show = run_anemone({"model", "show", model, "--json"});
    REQUIRE(show.exit_code == 0);
    return nlohmann::json::parse(show.out)["layers_spec"].get<std::string>();
  };
  const std::vector<std::vector<std::string>> starts = {
      {"--recipe", "deep", "--epochs", "3"},
      {"--layers", "4:1:1:tanh,1:0:0:identity", "--init", "random", "--epochs", "3"},
      {"--epochs", "3"}};
  for (const auto& start : starts) {
    INFO(start[0] << " " << start[1]);
    const std::string from = (f.dir / "from.model").string();
    auto r = f.train(from, start);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    // Only the data and an epoch count: before, every start but the default network's was
    // refused ("cannot warm-start layers ... from a model with layers ...").
    const std::string to = (f.dir / "to.model").string();
    r = f.train(to, {"--warm-start", from, "--epochs", "2"}, false);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK(layers_of(to) == layers_of(from));
    CHECK(nlohmann::json::parse(r.out)["epochs_run"].get<int>() <= 2);
    if (start[0] != "--epochs") CHECK_THAT(r.err, Catch::Contains("and its training options"));
  }
  // An architecture given beside the warm start is the user's: refused when it differs.
  const std::string deep = (f.dir / "deep.model").string();
  REQUIRE(f.train(deep, {"--recipe", "deep", "--epochs", "3"}).exit_code == 0);
  auto r = f.train((f.dir / "refused.model").string(), {"--warm-start", deep, "--hidden", "4"});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("cannot warm-start layers 4:2:2:tanh") &&
                        Catch::Contains("from a model with layers 16:2:2:tanh,16:2:2:tanh"));
  // An ensemble is trained afresh: a warm start beside --seeds is refused, not ignored.
  r = f.train((f.dir / "refused.model").string(), {"--warm-start", deep, "--seeds", "1-2"});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("--seeds trains an ensemble afresh"));
  CHECK_FALSE(std::filesystem::exists(f.dir / "refused.model"));
}

TEST_CASE(
    "train --linear-outputs auto chooses each output's start leaving one mission out and "
    "model show repeats it",
    "[cli][model][recipe]") {
  auto& f = fixture();
  // A second mission of the same system: the folds are the two missions.
  REQUIRE(run_anemone({"--db", f.db, "simulate", "--plan", "approach", "--mission", "m2", "--seed",
                       "4", "--duration", "40"})
              .exit_code == 0);
  const std::string model = (f.dir / "start.model").string();
  auto r = run_anemone({"--db",
                        f.db,
                        "train",
                        "--mission",
                        "m",
                        "--mission",
                        "m2",
                        "--inputs",
                        "tau_x,tau_z,tau_N",
                        "--outputs",
                        "depth,heading",
                        "--rate",
                        "10",
                        "--horizon",
                        "2",
                        "--hidden",
                        "4",
                        "--epochs",
                        "10",
                        "--linear-outputs",
                        "auto",
                        "--out",
                        model,
                        "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Catch::Contains("choosing each output's start") &&
                        Catch::Contains("leave one mission out") &&
                        Catch::Contains("start linear, fold 2/2: held-out error") &&
                        Catch::Contains("(mission m2 held out)") &&
                        Catch::Contains("start layers, fold 1/2"));
  const auto recipe = nlohmann::json::parse(r.out)["recipe"];
  CHECK(recipe["choice"] == "start");
  CHECK(recipe["fold_kind"] == "mission");
  CHECK(recipe["folds"] == 2);
  // The rule: an output keeps the linear start unless the layers' held-out error is lower.
  std::vector<std::string> linear;
  for (const char* output : {"depth", "heading"}) {
    const double a = recipe["scores"]["linear"]["outputs"][output];
    const double b = recipe["scores"]["layers"]["outputs"][output];
    if (!(b < a)) linear.emplace_back(output);
  }
  const std::string expected = linear.size() == 2 ? "all"
                               : linear.empty()   ? "none"
                                                  : linear.front();
  CHECK(recipe["linear_outputs"] == expected);
  auto show = run_anemone({"model", "show", model});
  REQUIRE(show.exit_code == 0);
  CHECK_THAT(
      show.out,
      Catch::Contains("chosen by cross-validation: start (--linear-outputs " + expected + ")") &&
          Catch::Contains("2 folds by mission") && Catch::Contains("layers per fold: "));
  // A warm start from it keeps the chosen start and chooses nothing.
  const std::string warm = (f.dir / "warm.model").string();
  r = run_anemone({"--db",
                   f.db,
                   "train",
                   "--mission",
                   "m",
                   "--mission",
                   "m2",
                   "--inputs",
                   "tau_x,tau_z,tau_N",
                   "--outputs",
                   "depth,heading",
                   "--rate",
                   "10",
                   "--horizon",
                   "2",
                   "--warm-start",
                   model,
                   "--epochs",
                   "2",
                   "--out",
                   warm,
                   "--json"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_FALSE(nlohmann::json::parse(r.out).contains("recipe"));
}
