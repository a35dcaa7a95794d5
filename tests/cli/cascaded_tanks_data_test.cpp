// The Cascaded Tanks benchmark through the real binary (skipped when ../shared/data is absent):
// ensemble 1 of bench/cascaded_tanks.sh (16 networks, seeds 101..116, its settings), trained on
// the estimation sequence only and simulated in free run over the validation sequence as the
// mean of the 16 models (eval --model ... --model ...). About 7 s on the shared 2-core machine.
#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "support.hpp"

using anemone::test::run_anemone;

namespace {

std::string mapping(const std::string& name) {
  return (anemone::test::source_dir() / "sample_missions" / "mappings" / name).string();
}

void run_ok(const std::vector<std::string>& args) {
  auto r = run_anemone(args);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
}

}  // namespace

TEST_CASE(
    "A seed ensemble trained on the Cascaded Tanks estimation sequence beats ARX on validation",
    "[cli][data][cascaded_tanks]") {
  anemone::test::TempDir dir;
  const std::string db = (dir / "ct.db").string();
  const std::string data = (anemone::test::data_dir() / "cascaded_tanks").string();
  const std::string predictions = (dir / "predictions.csv").string();
  run_ok({"--db", db, "-q", "import", "--mapping", mapping("cascaded_tanks_est.toml"), "--dir",
          data, "--mission", "est"});
  run_ok({"--db", db, "-q", "import", "--mapping", mapping("cascaded_tanks_val.toml"), "--dir",
          data, "--mission", "val"});
  // The settings of bench/cascaded_tanks.sh (chosen on the estimation data alone), every one
  // given explicitly so that a change of the command's defaults does not change this test.
  std::vector<std::string> eval = {
      "--db", db, "-q", "eval", "--mission", "val", "--json", "--export-predictions", predictions};
  for (int member = 1; member <= 16; ++member) {
    const std::string model = (dir / ("member" + std::to_string(member) + ".model")).string();
    run_ok({"--db",
            db,
            "-q",
            "train",
            "--mission",
            "est",
            "--inputs",
            "u",
            "--outputs",
            "y",
            "--rate",
            "0.25",
            "--layers",
            "16:2:2:tanh,16:2:2:tanh,1:2:2:tanh,1:0:0:identity",
            "--init",
            "random",
            "--optimizer",
            "adam",
            "--lr",
            "0.005",
            "--clip",
            "10",
            "--epochs",
            "3000",
            "--patience",
            "500",
            "--window",
            "400",
            "--train-warmup",
            "50",
            "--batch-windows",
            "1",
            "--val-fraction",
            "0.2",
            "--seed",
            std::to_string(100 + member),
            "--out",
            model});
    eval.insert(eval.end(), {"--model", model});
  }
  auto r = run_anemone(eval);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["models"].size() == 16);
  const double network = j["outputs"]["y"]["rmse"].get<double>();
  const double arx = j["baselines"]["arx"]["y"]["rmse"].get<double>();
  INFO("ensemble " << network << " V, ARX " << arx << " V");
  // The literature's protocol: all 1024 validation samples simulated, the first 5 excluded.
  CHECK(j["samples"].get<long long>() == 1019);
  CHECK(j["warmup_samples"].get<long long>() == 5);
  CHECK(std::isfinite(network));
  // Measured: 0.373 V for ensemble 1 against ARX 0.657 V (bench/RESULTS.md); published ARX
  // 0.685 V.
  CHECK(network < arx);

  // The exported predictions hold every validation row, warm-up rows flagged.
  std::istringstream csv(anemone::test::read_file(predictions));
  std::string line;
  std::getline(csv, line);
  CHECK(line == "segment,time_s,warmup,y,y_model");
  int rows = 0, warmup = 0;
  while (std::getline(csv, line)) {
    ++rows;
    // segment,time_s,warmup,...: the third field.
    const auto a = line.find(',');
    const auto b = line.find(',', a + 1);
    if (line.substr(b + 1, line.find(',', b + 1) - b - 1) == "1") ++warmup;
  }
  CHECK(rows == 1024);
  CHECK(warmup == 5);
}
