// The sweep report on real data (skipped when ../shared/data is absent): a reduced Tartan AUV
// sweep through the real binary, per mission on the run's training part (files 0 to 6) and its
// held-out part (7 to 9), then `anemone report` in every format, each read back: the tables that
// need stored models (seed ensembles, transfer, the best configuration on held-out data), the
// figures not blank, the PDF in poppler, the LaTeX in pdflatex, the HTML in Chromium when they are
// installed. About 20 s on the shared 2-core machine.
#include <QImage>
#include <filesystem>

#include <catch2/catch.hpp>

#include "external_tools.hpp"
#include "image_checks.hpp"
#include "support.hpp"

using anemone::test::run_anemone;

namespace {

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("a reduced Tartan sweep's report renders in every format", "[reports][data][tartan]") {
  anemone::test::TempDir dir;
  const std::string mappings = (anemone::test::source_dir() / "sample_missions/mappings").string();
  const std::string data = (anemone::test::data_dir() / "tartan_auv").string();
  // tartan.toml's data, training and evaluation settings on a smaller grid, fewer folds and at
  // most 30 epochs, per mission so that the transfer table is drawn too.
  anemone::test::write_file(dir / "tartan_small.toml", R"(name = "tartan-small"
[data]
missions = ["tartan_train", "tartan_test"]
inputs = ["tau_x", "tau_z", "tau_N"]
outputs = ["depth", "heading"]
rate = 10
[[data.import]]
mission = "tartan_train"
mapping = ")" + mappings + R"(/tartan_auv_train.toml"
dir = ")" + data + R"("
[[data.import]]
mission = "tartan_test"
mapping = ")" + mappings + R"(/tartan_auv_test.toml"
dir = ")" + data + R"("
[train]
horizon = 5
epochs = 30
[grid]
P = [1, 2]
Q = [1]
hidden = ["8"]
[cv]
scheme = "blocked_kfold"
folds = 3
seeds = [1, 2]
per_mission = true
[eval]
horizons = [5, "inf"]
warmup = 2.0
[report]
rank_by = { metric = "nrmse", horizon = 5 }
)");
  const std::string db = (dir / "tartan.db").string();
  auto run = run_anemone({"--db", db, "-q", "sweep", "run", (dir / "tartan_small.toml").string(),
                          "--workers", "2", "--json"});
  INFO(run.err);
  REQUIRE(run.exit_code == 0);
  const auto out = dir / "report";
  auto report = run_anemone({"--db", db, "report", "--out", out.string()});
  INFO(report.err);
  REQUIRE(report.exit_code == 0);

  const std::string html = anemone::test::read_file(out / "report.html");
  for (const char* section :
       {"Architectures", "Statistical comparison", "Transfer between missions",
        "Best configuration on held-out data", "Best configuration: Model and vehicle",
        "Best configuration: Residual tests", "Provenance"}) {
    INFO(section);
    CHECK(html.find(std::string(">") + section + "<") != std::string::npos);
  }
  CHECK(html.find("Ensemble") != std::string::npos);
  CHECK(html.find("tartan_test") != std::string::npos);
  CHECK(count(html, "<svg") >= 7);
  CHECK(html.find("<script") == std::string::npos);

  // Every figure has ink; the model's and the vehicle's outputs are both drawn.
  std::size_t figures = 0;
  for (const auto& e : std::filesystem::directory_iterator(out / "figures")) {
    if (e.path().extension() != ".png") continue;
    ++figures;
    INFO(e.path().filename().string());
    const QImage png = anemone::test::decode_png(anemone::test::read_file(e.path()));
    REQUIRE_FALSE(png.isNull());
    CHECK(anemone::test::ink_fraction(png) > 0.02);
  }
  CHECK(figures >= 7);
  for (const char* csv : {"architectures", "wilcoxon", "transfer", "provenance"}) {
    INFO(csv);
    CHECK(std::filesystem::file_size(out / "csv" / (std::string(csv) + ".csv")) > 50);
  }
  CHECK(std::filesystem::exists(out / "report.md"));

  if (anemone::test::have_tool("pdftoppm")) {
    anemone::test::TempDir pages_dir;
    const auto pages = anemone::test::pdf_pages(out / "report.pdf", pages_dir.path());
    CHECK(pages.size() >= 4);
    for (const auto& page : pages) CHECK(anemone::test::ink_above_footer(page) > 10);
  } else {
    WARN("pdftoppm not installed (poppler-utils): the PDF is not rasterized");
  }
  if (anemone::test::have_tool("pdflatex")) {
    std::string log;
    CHECK(anemone::test::pdflatex(out, "report.tex", log));
    INFO(log);
    CHECK(log.empty());
  } else {
    WARN("pdflatex not installed (texlive-latex-recommended): report.tex is not compiled");
  }
  if (anemone::test::have_tool("chromium")) {
    anemone::test::TempDir profile;
    const auto png = dir / "screenshot.png";
    REQUIRE(
        anemone::test::chromium_screenshot(out / "report.html", png, 1000, 3000, profile.path()));
    CHECK(anemone::test::ink_fraction(anemone::test::decode_png(anemone::test::read_file(png))) >
          0.03);
  } else {
    WARN("chromium not installed: the HTML is not rendered in a browser");
  }
}
