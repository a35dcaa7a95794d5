// Recipes (pipeline.hpp, docs/engine.md "Recipes"): what --recipe deep sets, when --recipe auto
// chooses, the step cap it relies on, and the choice itself on systems whose answer is known.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/schema/error.hpp"

using namespace anemone;
using namespace anemone::analysis;

namespace {

// A deterministic uniform draw in [0, 1) (a 64-bit LCG: the same sequence on every platform).
struct Lcg {
  std::uint64_t state;
  double next() {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) / 9007199254740992.0;
  }
};

SequenceSet siso(const Matrix& u, const Matrix& y, double rate_hz) {
  SequenceSet set;
  set.rate_hz = rate_hz;
  set.input_channels = {{"u", "", false}};
  set.output_channels = {{"y", "", false}};
  set.inputs = {u};
  set.outputs = {y};
  set.start_s = {0.0};
  set.mission = {"m"};
  return set;
}

// Input held for `hold` samples at a level drawn in [0, 10).
Matrix held_steps(Index n, Index hold, std::uint64_t seed) {
  Lcg r{seed};
  Matrix u(n, 1);
  double level = 0.0;
  for (Index k = 0; k < n; ++k) {
    if (k % hold == 0) level = 10.0 * r.next();
    u(k, 0) = level;
  }
  return u;
}

// Two tanks, orifice outflows (sqrt), the upper one overflowing at 10: strongly nonlinear.
Matrix two_tanks(const Matrix& u) {
  Matrix y(u.rows(), 1);
  double h1 = 2.0, h2 = 2.0;
  for (Index k = 0; k < u.rows(); ++k) {
    for (int i = 0; i < 4; ++i) {
      h1 = std::min(10.0, h1 + (0.05 * u(k, 0) - 0.07 * std::sqrt(std::max(h1, 0.0))));
      h2 += 0.07 * std::sqrt(std::max(h1, 0.0)) - 0.07 * std::sqrt(std::max(h2, 0.0));
    }
    y(k, 0) = h2;
  }
  return y;
}

// A second-order linear system with a little measurement noise.
Matrix linear_system(const Matrix& u, std::uint64_t seed) {
  Lcg r{seed};
  Matrix y(u.rows(), 1);
  double y1 = 0.0, y2 = 0.0, u1 = 0.0;
  for (Index k = 0; k < u.rows(); ++k) {
    const double v = 1.5 * y1 - 0.7 * y2 + 0.2 * u1;
    y2 = y1;
    y1 = v;
    u1 = u(k, 0);
    y(k, 0) = v + 0.01 * (r.next() - 0.5);
  }
  return y;
}

const TrainOptionValues kSiso = {{"inputs", "u"}, {"outputs", "y"}, {"rate", "0.25"}};

TrainOptionValues with(TrainOptionValues v, const std::string& name, const std::string& value) {
  v[name] = value;
  return v;
}

}  // namespace

TEST_CASE("--recipe deep sets its options where none is given", "[analysis][recipe]") {
  const TrainJob deep = make_train_job(with(kSiso, "recipe", "deep"));
  CHECK(deep.options.init_kind == InitKind::Random);
  CHECK(deep.options.initial_state == InitialState::Zero);
  REQUIRE(deep.layers);
  CHECK(*deep.layers == "16:2:2:tanh,16:2:2:tanh,1:2:2:tanh,1:0:0:identity");
  CHECK(deep.options.window == 400);
  CHECK(deep.options.batch_windows == 1);
  CHECK(deep.options.epochs == 3000);
  CHECK(deep.options.patience == 500);
  CHECK(deep.options.max_steps == kDeepRecipeMaxSteps);
  CHECK(deep.options.cv_folds == 3);

  // Two outputs: the last two layers have one neuron per output.
  TrainOptionValues two = with(with(kSiso, "recipe", "deep"), "outputs", "y,z");
  CHECK(*make_train_job(two).layers == "16:2:2:tanh,16:2:2:tanh,2:2:2:tanh,2:0:0:identity");

  // Options given beside it win; the ones --layers replaces are refused.
  CHECK(make_train_job(with(with(kSiso, "recipe", "deep"), "window", "300")).options.window == 300);
  CHECK_THROWS_AS(make_train_job(with(with(kSiso, "recipe", "deep"), "hidden", "8")), Error);

  // poles: the linear start with the layers' poles from the linear model.
  const TrainJob poles = make_train_job(with(kSiso, "recipe", "poles"));
  CHECK(poles.options.init_kind == InitKind::Linear);
  CHECK(poles.options.linear_poles);
  CHECK(poles.options.min_steps == 0);
  CHECK(!poles.layers);
  CHECK_THROWS_WITH(make_train_job(with(with(kSiso, "recipe", "poles"), "init", "random")),
                    Catch::Contains("--layer-poles linear needs --init linear"));

  // layers: the linear start's path silent for every output; --linear-outputs names the ones kept.
  CHECK(make_train_job(with(kSiso, "recipe", "layers")).options.random_outputs ==
        std::vector<int>{0});
  const TrainOptionValues two_outputs = with(kSiso, "outputs", "y,z");
  CHECK(make_train_job(with(two_outputs, "linear-outputs", "z")).options.random_outputs ==
        std::vector<int>{0});
  CHECK(make_train_job(with(two_outputs, "linear-outputs", "z,y")).options.random_outputs.empty());
  CHECK(make_train_job(with(two_outputs, "linear-outputs", "all")).options.random_outputs.empty());
  CHECK_THROWS_WITH(make_train_job(with(two_outputs, "linear-outputs", "depth")),
                    Catch::Contains("'depth' is not one of --outputs (y,z)"));
  CHECK_THROWS_WITH(make_train_job(with(with(kSiso, "linear-outputs", "none"), "init", "random")),
                    Catch::Contains("--linear-outputs needs --init linear"));

  // linear and auto are the options' own defaults.
  const TrainJob linear = make_train_job(with(kSiso, "recipe", "linear"));
  const TrainJob plain = make_train_job(kSiso);
  CHECK(linear.options.init_kind == InitKind::Linear);
  CHECK(plain.options.init_kind == InitKind::Linear);
  CHECK(!plain.layers);
  CHECK(plain.options.max_steps == 0);
  CHECK_FALSE(plain.options.linear_poles);
}

TEST_CASE("--recipe auto chooses only when the command leaves the model to it",
          "[analysis][recipe]") {
  CHECK(recipe_is_auto(kSiso));
  CHECK(recipe_is_auto(with(kSiso, "seed", "7")));
  CHECK(recipe_is_auto(with(kSiso, "recipe", "auto")));
  CHECK(recipe_is_auto(with(kSiso, "horizon", "inf")));
  CHECK_FALSE(recipe_is_auto(with(kSiso, "horizon", "5")));
  CHECK_FALSE(recipe_is_auto(with(kSiso, "recipe", "linear")));
  CHECK_FALSE(recipe_is_auto(with(kSiso, "recipe", "deep")));
  CHECK_FALSE(recipe_is_auto(with(kSiso, "recipe", "layers")));
  for (const char* name : kRecipeKeys) {
    INFO(name);
    CHECK_FALSE(recipe_is_auto(with(kSiso, name, "1")));
  }
  // Nothing is trained when the command chose the recipe and left the start as it is.
  const Matrix u = held_steps(200, 20, 3);
  for (const auto& [name, value] :
       std::vector<std::pair<std::string, std::string>>{{"hidden", "4"},
                                                        {"horizon", "5"},
                                                        {"init", "linear"},
                                                        {"init", "random"},
                                                        {"linear-outputs", "all"},
                                                        {"recipe", "linear"},
                                                        {"recipe", "layers"},
                                                        {"layer-poles", "random"},
                                                        {"initial-state", "zero"},
                                                        {"trainer", "batch"}}) {
    INFO(name << " " << value);
    const TrainOptionValues options = with(with(kSiso, "hidden", "4"), name, value);
    CHECK_FALSE(start_is_auto(options));
    const RecipeChoice given = choose_recipe(options, siso(u, linear_system(u, 4), 0.25));
    CHECK(given.scores.empty());
    CHECK(given.kind.empty());
    CHECK(given.options == options);
  }
  CHECK(start_is_auto(with(kSiso, "linear-outputs", "auto")));
  CHECK(start_is_auto(with(with(kSiso, "linear-outputs", "auto"), "hidden", "4")));
  CHECK_FALSE(recipe_is_auto(with(kSiso, "linear-outputs", "auto")));
  // Before the choice, auto trains as the linear start.
  CHECK(make_train_job(with(kSiso, "linear-outputs", "auto")).options.random_outputs.empty());
}

namespace {

// `n` segments of `samples` each, segment s of mission missions[s].
SequenceSet segments(const std::vector<std::string>& missions, Index samples) {
  SequenceSet set = siso(Matrix(0, 1), Matrix(0, 1), 1.0);
  set.inputs.clear();
  set.outputs.clear();
  set.start_s.clear();
  set.mission.clear();
  for (std::size_t s = 0; s < missions.size(); ++s) {
    const Matrix u = held_steps(samples, 10, s + 1);
    set.inputs.push_back(u);
    set.outputs.push_back(linear_system(u, s + 1));
    set.start_s.push_back(1000.0 * static_cast<double>(s));
    set.mission.push_back(missions[s]);
  }
  return set;
}

// Every segment of `data` is scored in exactly one fold and trained on in every other one.
void check_partition(const SequenceSet& data, const ChoiceFolds& folds) {
  Index tested = 0;
  for (int f = 0; f < folds.folds(); ++f) {
    CHECK(folds.train[f].samples() + folds.test[f].samples() == data.samples());
    for (const auto& mask : folds.held[f]) CHECK(mask.all());
    tested += folds.test[f].samples();
  }
  CHECK(tested == data.samples());
}

}  // namespace

TEST_CASE("the choices' folds are whole recordings: missions, else segments, else blocks",
          "[analysis][recipe]") {
  // Two missions, one of them in two segments: leave one mission out.
  const SequenceSet two = segments({"a", "b", "b"}, 100);
  const ChoiceFolds by_mission = choice_folds(two);
  CHECK(by_mission.kind == "mission");
  REQUIRE(by_mission.folds() == 2);
  CHECK(by_mission.held_out[0] == std::vector<std::string>{"a"});
  CHECK(by_mission.held_out[1] == std::vector<std::string>{"b"});
  CHECK(by_mission.test[0].segments() == 1);
  CHECK(by_mission.train[0].mission == std::vector<std::string>{"b", "b"});
  CHECK(by_mission.test[1].mission == std::vector<std::string>{"b", "b"});
  check_partition(two, by_mission);

  // One mission in three segments: leave one segment out.
  const SequenceSet three = segments({"a", "a", "a"}, 100);
  const ChoiceFolds by_segment = choice_folds(three);
  CHECK(by_segment.kind == "segment");
  REQUIRE(by_segment.folds() == 3);
  CHECK(by_segment.held_out[1] == std::vector<std::string>{"a#2"});
  CHECK(by_segment.test[1].start_s == std::vector<double>{1000.0});
  check_partition(three, by_segment);

  // Seven missions: five folds of whole missions, neighbours together.
  const SequenceSet seven = segments({"m1", "m2", "m3", "m4", "m5", "m6", "m7"}, 60);
  const ChoiceFolds five = choice_folds(seven);
  CHECK(five.kind == "mission");
  REQUIRE(five.folds() == kMaxGroupFolds);
  std::size_t held = 0;
  for (int f = 0; f < five.folds(); ++f) {
    CHECK_FALSE(five.held_out[f].empty());
    held += five.held_out[f].size();
    for (const auto& m : five.test[f].mission) {
      CHECK(std::find(five.train[f].mission.begin(), five.train[f].mission.end(), m) ==
            five.train[f].mission.end());
    }
  }
  CHECK(held == 7);
  check_partition(seven, five);

  // One segment: consecutive blocks, each scored on its own samples of the whole sequence.
  const SequenceSet one = segments({"a"}, 300);
  const ChoiceFolds blocks = choice_folds(one);
  CHECK(blocks.kind == "block");
  REQUIRE(blocks.folds() == kRecipeFolds);
  Index scored = 0;
  for (int f = 0; f < blocks.folds(); ++f) {
    REQUIRE(blocks.held[f].size() == 1);
    scored += blocks.held[f][0].count();
    CHECK(blocks.train[f].samples() + blocks.held[f][0].count() == 300);
  }
  CHECK(scored == 300);
}

TEST_CASE("--linear-outputs auto chooses each output's start on the folds", "[analysis][recipe]") {
  // Two outputs, three missions: leave one mission out, the linear start against the layers.
  SequenceSet data = segments({"a", "b", "c"}, 400);
  data.output_channels = {{"y", "", false}, {"z", "", false}};
  for (auto& y : data.outputs) {
    Matrix two(y.rows(), 2);
    two.col(0) = y.col(0);
    two.col(1) = y.col(0).array().tanh();
    y = two;
  }
  TrainOptionValues options = with(with(kSiso, "outputs", "y,z"), "hidden", "4");
  options["linear-outputs"] = "auto";
  options["epochs"] = "20";
  options["rate"] = "1";
  const RecipeChoice choice = choose_recipe(options, data);
  CHECK(choice.kind == "start");
  CHECK(choice.fold_kind == "mission");
  REQUIRE(choice.scores.size() == 2);
  CHECK(choice.scores[0].recipe == "linear");
  CHECK(choice.scores[1].recipe == "layers");
  std::vector<std::string> linear;
  for (std::size_t c = 0; c < 2; ++c) {
    for (const auto& s : choice.scores) {
      REQUIRE(s.folds.size() == 3);
      REQUIRE(s.outputs.size() == 2);
      CHECK(std::isfinite(s.outputs[c]));
    }
    if (!(choice.scores[1].outputs[c] < choice.scores[0].outputs[c]))
      linear.push_back(choice.output_names[c]);
  }
  const std::string expected = linear.size() == 2 ? "all"
                               : linear.empty()   ? "none"
                                                  : join_option_list(linear);
  CHECK(choice.linear_outputs == expected);
  CHECK(choice.options.at("linear-outputs") == expected);
  CHECK_FALSE(choice.options.contains("recipe"));
  // Seeded: the same data and options choose the same, with any number of threads.
  const RecipeChoice again = choose_recipe(options, data, {}, 2);
  CHECK(again.linear_outputs == choice.linear_outputs);
  CHECK(again.scores[1].mean == choice.scores[1].mean);
  // The chosen options train.
  CHECK_NOTHROW(make_train_job(choice.options));
}

TEST_CASE("--max-steps caps the optimizer steps whatever --epochs says", "[analysis][recipe]") {
  const Matrix u = held_steps(1200, 25, 5);
  const SequenceSet data = siso(u, linear_system(u, 6), 0.25);
  TrainOptionValues options = with(with(kSiso, "window", "100"), "batch-windows", "2");
  options["epochs"] = "50";
  options["patience"] = "0";
  options["cv-folds"] = "0";
  ModelFile model = new_model(make_train_job(options), data, {"m"}, {});
  const TrainSummary free = fit_model(model, data);
  CHECK(free.epochs_run == 50);
  const Index steps_per_epoch = (free.windows + 1) / 2;
  REQUIRE(steps_per_epoch > 1);
  // One step short of three epochs' worth still runs the third epoch: at most ceil(N / steps).
  options["max-steps"] = std::to_string(3 * steps_per_epoch - 1);
  model = new_model(make_train_job(options), data, {"m"}, {});
  CHECK(fit_model(model, data).epochs_run == 3);
  options["max-steps"] = "1";
  model = new_model(make_train_job(options), data, {"m"}, {});
  CHECK(fit_model(model, data).epochs_run == 1);
}

TEST_CASE(
    "--recipe auto keeps the linear start on a linear system and takes the deep recipe on "
    "two tanks with an overflow",
    "[analysis][recipe]") {
  const Matrix u = held_steps(700, 25, 11);
  const RecipeChoice tanks = choose_recipe(kSiso, siso(u, two_tanks(u), 0.25));
  REQUIRE(tanks.scores.size() == 3);
  CHECK(tanks.scores[0].recipe == "linear");
  CHECK(tanks.scores[1].recipe == "poles");
  CHECK(tanks.scores[2].recipe == "deep");
  for (const auto& s : tanks.scores) {
    REQUIRE(s.folds.size() == static_cast<std::size_t>(kRecipeFolds));
    double mean = 0.0;
    for (double e : s.folds) {
      CHECK(std::isfinite(e));
      CHECK(e >= 0.0);
      mean += e / kRecipeFolds;
    }
    CHECK(s.mean == Approx(mean));
  }
  CHECK(tanks.recipe == "deep");
  CHECK(tanks.scores[2].mean < tanks.scores[0].mean);
  CHECK(tanks.scores[2].mean < tanks.scores[1].mean);
  CHECK(tanks.options.at("recipe") == "deep");
  const Matrix v = held_steps(400, 25, 13);
  const RecipeChoice linear = choose_recipe(kSiso, siso(v, linear_system(v, 12), 0.25));
  REQUIRE(linear.scores.size() == 3);
  CHECK(linear.recipe == "linear");
  CHECK(linear.options.at("recipe") == "linear");
}

TEST_CASE("--recipe auto keeps linear when a fold is too short to train", "[analysis][recipe]") {
  // 90 samples: each fold trains on 60, whose 48 training samples hold no window longer than
  // the 50-sample warm-up.
  const Matrix u = held_steps(90, 10, 7);
  const RecipeChoice tiny = choose_recipe(kSiso, siso(u, two_tanks(u), 0.25));
  REQUIRE(tiny.scores.size() == 3);
  CHECK(tiny.undecided);
  CHECK(tiny.recipe == "linear");
  CHECK(tiny.options.at("recipe") == "linear");
}
