// Sweep specs: keys are train's option names, errors name the key and its line.
#include <catch2/catch.hpp>

#include "anemone/schema/error.hpp"
#include "anemone/sweeps/spec.hpp"

namespace sw = anemone::sweeps;

namespace {

const std::string kHead = "name = \"s\"\n[data]\nmissions = [\"a\", \"b\"]\nrate = 20\n";

sw::SweepSpec parse(const std::string& text) { return sw::parse_sweep_spec(text, "s.toml", "/d"); }

}  // namespace

TEST_CASE("a grid is the product of its axes in the file's order, the last varying fastest",
          "[sweeps][spec]") {
  const auto spec = parse(kHead + "[grid]\nP = [1, 2]\nhidden = [\"4\", \"8,8\"]\nlr = [0.01]\n");
  const auto configs = spec.configurations();
  REQUIRE(configs.size() == 4);
  CHECK(configs[0].at("P") == "1");
  CHECK(configs[0].at("hidden") == "4");
  CHECK(configs[1].at("hidden") == "8,8");
  CHECK(configs[2].at("P") == "2");
  CHECK(configs[3].at("lr") == "0.01");
  CHECK(configs[3].at("rate") == "20");
}

TEST_CASE("spec errors name the file, the line and the key", "[sweeps][spec]") {
  CHECK_THROWS_WITH(parse(kHead + "[train]\nepoch = 3\n"),
                    Catch::Contains("s.toml: line 6") && Catch::Contains("'epoch'"));
  CHECK_THROWS_WITH(parse(kHead + "[grid]\nrate = [10, 20]\n"),
                    Catch::Contains("line 6") && Catch::Contains("[data]"));
  CHECK_THROWS_WITH(parse(kHead + "[grid]\nP = [\"x\"]\n"), Catch::Contains("--P"));
  CHECK_THROWS_WITH(parse(kHead + "[train]\nseed = 3\n"), Catch::Contains("[cv] seeds"));
  CHECK_THROWS_WITH(parse(kHead + "[colour]\n"), Catch::Contains("unknown key 'colour'"));
  CHECK_THROWS_WITH(parse(kHead + "[train]\nlayers = \"4:1:1,2:1:1\"\n[grid]\nhidden = [\"4\"]\n"),
                    Catch::Contains("--layers"));
  CHECK_THROWS_WITH(parse(kHead + "[cv]\nscheme = \"train_test\"\ntrain = [\"a\"]\n"),
                    Catch::Contains("test = [...]"));
  CHECK_THROWS_WITH(parse(kHead + "[eval]\nhorizons = [5, 5.0]\n"),
                    Catch::Contains("listed twice"));
  // A mission listed twice was trained on twice (its samples counted double).
  CHECK_THROWS_WITH(
      parse(kHead + "[cv]\nscheme = \"train_test\"\ntrain = [\"a\", \"a\"]\ntest = [\"b\"]\n"),
      Catch::Contains("line 7") && Catch::Contains("'a' is listed twice"));
  // A grid beyond kMaxSweepTrials (a million trials took about 6 GB to plan) is refused at once.
  std::string lrs;
  for (int i = 1; i <= 400; ++i) lrs += (i > 1 ? ", " : "") + std::to_string(i) + "e-5";
  CHECK_THROWS_WITH(parse(kHead + "[grid]\nlr = [" + lrs + "]\nwindow = [" +
                          "100, 200, 300]\nhidden = [\"1\", \"2\", \"3\", \"4\"]\n"
                          "[cv]\nfolds = 100\nseeds = [1, 2]\n"),
                    Catch::Contains("960000 trials, more than 100000"));
  CHECK_NOTHROW(parse(kHead + "[grid]\nlr = [" + lrs + "]\n[cv]\nfolds = 100\n"));
}

TEST_CASE("values train would refuse fail when the spec is read, naming their line",
          "[sweeps][spec]") {
  // Before, each failed only after the missions were synchronized, without file or line, or
  // said that a key given was missing.
  const std::string data = "[data]\nmissions = [\"a\", \"b\"]\n";
  CHECK_THROWS_WITH(parse("name = \"\"\n" + data + "rate = 20\n"),
                    Catch::Contains("s.toml: line 1: name: must not be empty"));
  CHECK_THROWS_WITH(
      parse("name = \"s\"\n" + data + "rate = 0\n"),
      Catch::Contains("s.toml: line 4: [data] rate:") && Catch::Contains("must be > 0 Hz"));
  CHECK_THROWS_WITH(parse("name = \"s\"\n" + data),
                    Catch::Contains("s.toml: line 2: [data]: missing key 'rate'"));
  CHECK_THROWS_WITH(
      parse(kHead + "[train]\nepochs = 0\n"),
      Catch::Contains("s.toml: line 6: [train] epochs:") && Catch::Contains("epochs must be >= 1"));
  CHECK_THROWS_WITH(parse(kHead + "[grid]\nhidden = [\"4\"]\nP = [1,\n -1]\n"),
                    Catch::Contains("s.toml: line 8: [grid] P: --P and --Q must be from 0 to 100"));
  CHECK_THROWS_WITH(parse(kHead + "[grid]\nlr = [-0.01]\n"),
                    Catch::Contains("s.toml: line 6: [grid] lr:"));
}

TEST_CASE("paths in a spec are relative to the spec file", "[sweeps][spec]") {
  const auto spec = parse(kHead +
                          "[[data.import]]\nmission = \"a\"\nmapping = \"m/x.toml\"\n"
                          "dir = \"/abs/dir\"\n");
  REQUIRE(spec.imports.size() == 1);
  CHECK(spec.imports[0].mapping == std::filesystem::path("/d/m/x.toml"));
  CHECK(spec.imports[0].dir == std::filesystem::path("/abs/dir"));
}

TEST_CASE("horizons and rank_by are canonical text", "[sweeps][spec]") {
  const auto spec = parse(kHead +
                          "[eval]\nhorizons = [2, 0.5, \"inf\"]\n[report]\nrank_by = "
                          "{ metric = \"fit_pct\", horizon = 0.5 }\n");
  CHECK(spec.horizons == std::vector<std::string>{"2", "0.5", "inf"});
  CHECK(spec.rank_by.horizon == "0.5");
  CHECK(spec.rank_by.metric == "fit_pct");
  CHECK(parse(kHead).rank_by.horizon == "inf");
}

TEST_CASE("[eval] predictor and past choose eval's window predictor, and only then enter the id",
          "[sweeps][spec]") {
  const std::string horizons = "[eval]\nhorizons = [2, 5]\n";
  const auto plain = parse(kHead + horizons);
  CHECK(plain.predictor == anemone::analysis::Predictor::Anchor);
  // The default written out is the same sweep: its id does not move.
  CHECK(parse(kHead + horizons + "predictor = \"anchor\"\n").canonical() == plain.canonical());
  const auto d = parse(kHead + horizons + "predictor = \"disturbance\"\npast = 10\n");
  CHECK(d.predictor == anemone::analysis::Predictor::Disturbance);
  CHECK(d.past_s == 10.0);
  CHECK(d.canonical() != plain.canonical());
  CHECK(d.canonical()["eval"]["predictor"] == "disturbance");
  CHECK_THROWS_WITH(parse(kHead + horizons + "predictor = \"kalman\"\n"),
                    Catch::Contains("[eval] predictor") && Catch::Contains("unknown predictor"));
  CHECK_THROWS_WITH(parse(kHead + horizons + "past = 10\n"),
                    Catch::Contains("[eval] past") && Catch::Contains("disturbance"));
  CHECK_THROWS_WITH(parse(kHead + "[eval]\nhorizons = [5, \"inf\"]\npredictor = \"disturbance\"\n"),
                    Catch::Contains("every horizon finite"));
}

TEST_CASE("two spellings of one grid value are refused as a duplicate, naming both",
          "[sweeps][spec]") {
  // Before, the values were compared as written: "8,4" and "8, 4" planned the same trials twice.
  CHECK_THROWS_WITH(parse(kHead + "[grid]\nhidden = [\"8,4\", \"8, 4\"]\n"),
                    Catch::Contains("line 6") &&
                        Catch::Contains("the value '8, 4' is the value '8,4' listed twice") &&
                        Catch::Contains("train reads both as 8,4"));
  CHECK_THROWS_WITH(parse(kHead + "[grid]\nlr = [0.001, \"1e-3\"]\n"),
                    Catch::Contains("the value '1e-3' is the value '0.001' listed twice"));
  // The same text twice, as before.
  CHECK_THROWS_WITH(parse(kHead + "[grid]\nhidden = [\"4\", \"4\"]\n"),
                    Catch::Contains("the value '4' is listed twice"));
  // Different values still make a grid.
  CHECK(parse(kHead + "[grid]\nhidden = [\"8,4\", \"4,8\"]\n").configurations().size() == 2);
}
