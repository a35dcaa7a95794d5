// anemone report --model: a trained model's report on a simulated mission, through the binary.
#include <filesystem>

#include <catch2/catch.hpp>

#include "support.hpp"

using anemone::test::run_anemone;

namespace {

struct Fixture {
  anemone::test::TempDir dir;
  std::string db = (dir / "m.db").string();
  std::string model = (dir / "a.model").string();
  Fixture() {
    for (const char* plan : {"transit", "approach"}) {
      REQUIRE(run_anemone({"--db", db, "simulate", "--plan", plan, "--mission", plan, "--duration",
                           "60", "--seed", "3"})
                  .exit_code == 0);
    }
    REQUIRE(run_anemone({"--db", db, "train", "--mission", "transit", "--rate", "10", "--hidden",
                         "4", "--epochs", "3", "--out", model, "--window", "200", "--seed", "5",
                         "--patience", "0"})
                .exit_code == 0);
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

}  // namespace

TEST_CASE("report writes a model's report on a held-out mission in every format", "[cli][report]") {
  auto& f = fixture();
  const auto out = f.dir / "report-approach";
  auto r = run_anemone({"--db", f.db, "report", "--model", f.model, "--mission", "approach",
                        "--out", out.string(), "--horizons", "5,inf"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  for (const char* file : {"report.html", "report.pdf", "report.md", "report.tex",
                           "csv/metrics-1.csv", "csv/metrics-2.csv", "figures/outputs.png",
                           "figures/outputs.pdf", "tables/metrics-1.tex"}) {
    INFO(file);
    CHECK(std::filesystem::exists(out / file));
  }
  const std::string html = anemone::test::read_file(out / "report.html");
  CHECK(html.find("on approach") != std::string::npos);
  CHECK(html.find("horizon 5 s") != std::string::npos);
  CHECK(html.find("horizon inf (pure simulation)") != std::string::npos);
  CHECK(html.find(">hold<") != std::string::npos);
  CHECK(html.find("training-data figures") == std::string::npos);
  CHECK(html.find("anemone report --model") != std::string::npos);  // provenance
  CHECK(anemone::test::read_file(out / "figures/outputs.png").rfind("\x89PNG", 0) == 0);
  CHECK(anemone::test::read_file(out / "report.pdf").rfind("%PDF-", 0) == 0);
}

TEST_CASE("report on the training mission says so, and formats can be chosen", "[cli][report]") {
  auto& f = fixture();
  const auto out = f.dir / "report-transit";
  auto r = run_anemone({"--db", f.db, "report", "--model", f.model, "--mission", "transit", "--out",
                        out.string(), "--format", "md,csv"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(std::filesystem::exists(out / "report.md"));
  CHECK_FALSE(std::filesystem::exists(out / "report.html"));
  CHECK(anemone::test::read_file(out / "report.md").find("training-data figures") !=
        std::string::npos);
}

TEST_CASE("report refuses an unknown format and a missing model with exit code 1",
          "[cli][report]") {
  auto& f = fixture();
  auto bad_format = run_anemone({"--db", f.db, "report", "--model", f.model, "--mission",
                                 "approach", "--out", (f.dir / "x").string(), "--format", "docx"});
  CHECK(bad_format.exit_code == 1);
  CHECK(bad_format.err.find("docx") != std::string::npos);
  auto no_model = run_anemone({"--db", f.db, "report", "--model", (f.dir / "none.model").string(),
                               "--mission", "approach", "--out", (f.dir / "y").string()});
  CHECK(no_model.exit_code == 1);
  CHECK(run_anemone({"--db", f.db, "report", "--mission", "approach"}).exit_code == 2);
  // Accepted before: two identical tables, a folder named "-", a negative warm-up; and a
  // sweep's report ignored --horizons and --warmup.
  auto refused = [&](std::vector<std::string> extra, const std::string& text) {
    std::vector<std::string> args = {"--db", f.db, "report"};
    args.insert(args.end(), extra.begin(), extra.end());
    auto r = run_anemone(args);
    INFO(r.err);
    CHECK(r.exit_code == 1);
    CHECK(r.err.find(text) != std::string::npos);
  };
  const std::string out = (f.dir / "z").string();
  refused({"--model", f.model, "--mission", "approach", "--out", out, "--horizons", "2,2"},
          "--horizons: 2 is given twice");
  refused({"--model", f.model, "--mission", "approach", "--out", "-"},
          "--out names the report's folder");
  refused({"--model", f.model, "--mission", "approach", "--out", out, "--warmup", "-5"},
          "--warmup must be a number of seconds >= 0, got -5");
  refused({"--out", out, "--horizons", "5"},
          "--horizons, --warmup, --predictor and --past go with --model");
  refused({"--out", out, "--predictor", "disturbance"},
          "--horizons, --warmup, --predictor and --past go with --model");
  CHECK_FALSE(std::filesystem::exists(out));
  CHECK_FALSE(std::filesystem::exists("-"));
}
