// The comparative sweep report from synthetic trials whose ranking, flags and tests are known.
#include <QImage>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include <catch2/catch.hpp>

#include "anemone/reports/statistics.hpp"
#include "anemone/reports/sweep_report.hpp"
#include "anemone/reports/writers.hpp"
#include "anemone/schema/error.hpp"
#include "image_checks.hpp"
#include "support.hpp"
#include "sweep_fixture.hpp"

using namespace anemone;
using namespace anemone::reports;
using namespace anemone::test::sweep_fixture;

namespace {

const Section& section(const Document& d, const std::string& title) {
  for (const auto& s : d.sections) {
    if (s.title == title) return s;
  }
  FAIL("no section " << title);
  throw;
}

template <typename T>
const T& first(const Section& s) {
  for (const auto& b : s.blocks) {
    if (const auto* x = std::get_if<T>(&b)) return *x;
  }
  FAIL("no block of that kind in " << s.title);
  throw;
}

}  // namespace

TEST_CASE("configurations are ranked by their mean score and flagged against naive baselines",
          "[reports][sweep]") {
  const auto summaries = summarize_configurations(synthetic_sweep());
  REQUIRE(summaries.size() == 8);
  CHECK(summaries.front().configuration == "P=2 Q=1 hidden=8");
  // Rank metric: fit at 5 s averaged over depth (base) and heading (base - 5).
  CHECK(summaries.front().score == Approx(73.0 - 2.5));
  CHECK(summaries.front().trials == kFolds * kSeeds);
  for (std::size_t i = 0; i < summaries.size(); ++i) {
    CHECK(summaries[i].rank == static_cast<int>(i + 1));
    if (i > 0) CHECK(summaries[i].score < summaries[i - 1].score);
  }
  // Hold (fit 59.5 at 5 s) has the lower RMSE exactly where base < 59.5 (depth) or
  // base - 5 < 59.5 (heading): bases 50, 55, 58, 60, 63 of the eight.
  for (const auto& a : architectures()) {
    const auto it = std::find_if(summaries.begin(), summaries.end(),
                                 [&](const auto& s) { return s.configuration == a.label(); });
    REQUIRE(it != summaries.end());
    INFO(a.label());
    CHECK(it->beaten_by_naive == (a.base() - 5.0 < kHoldFit5));
    CHECK(it->parameters == a.parameters());
  }
}

TEST_CASE("the architecture table has mean +- std per horizon and output, bold best, baselines",
          "[reports][sweep]") {
  const Document d = build_sweep_report(synthetic_sweep());
  const Table& t = first<Table>(section(d, "Architectures"));
  // Configuration, parameters, fit and RMSE per horizon and output, the per-seed score, training
  // time, rank (no ensemble column without ensembles).
  REQUIRE(t.columns.size() == 1 + 1 + 2 * 2 * 2 + 1 + 2);
  REQUIRE(t.rows.size() == 8 + 3);
  CHECK(t.rows[0][0].text == "P=2 Q=1 hidden=8");
  CHECK(t.rows[8][0].text == "hold");
  CHECK(t.rows[9][0].text == "training mean");
  CHECK(t.rows[10][0].text == "ARX");
  // Column 2: fit depth at 5 s. The best architecture: 73 +- the std of {-1,-.5,0,.5,1} twice.
  CHECK(t.columns[2].group == "horizon 5 s");
  CHECK(*t.rows[0][2].value == Approx(73.0));
  CHECK(*t.rows[0][2].spread == Approx(std::sqrt(5.0 / 9.0)));
  CHECK(t.rows[0][2].bold);
  for (std::size_t r = 1; r < t.rows.size(); ++r) CHECK_FALSE(t.rows[r][2].bold);
  // Column 3: RMSE depth at 5 s, lower is better: the same row.
  CHECK(t.rows[0][3].bold);
  // At inf, ARX (fit 55) beats every architecture's depth fit (at most 53): the baseline is bold.
  const std::size_t inf_fit_depth = 6;
  CHECK(t.columns[inf_fit_depth].group == "horizon inf (pure simulation)");
  CHECK(t.rows[10][inf_fit_depth].bold);
  CHECK_FALSE(t.rows[0][inf_fit_depth].bold);
  // Flags and ranks.
  std::size_t flagged = 0;
  for (std::size_t r = 0; r < 8; ++r) flagged += t.rows[r][0].flagged ? 1 : 0;
  CHECK(flagged == 5);
  CHECK(*t.rows[7].back().value == 8.0);
  // The per-seed score: fit at 5 s averaged over outputs, over folds and seeds.
  CHECK(t.columns[10].header == "Per seed");
  CHECK(t.columns[10].group == "fit, horizon 5 s");
  CHECK(*t.rows[0][10].value == Approx(73.0 - 2.5));
  CHECK(t.rows[0][10].bold);
  CHECK(*t.rows[8][10].value == Approx(kHoldFit5));  // hold: 59.5 on both outputs
}

TEST_CASE("the seed ensemble's score stands beside the per-seed mean", "[reports][sweep]") {
  const SweepReportInput input = synthetic_sweep_with_ensembles();
  const auto summaries = summarize_configurations(input);
  CHECK(summaries.front().ensemble_score == Approx(73.0 + 1.0 - 2.5));
  CHECK(summaries.front().ensemble_std == Approx(std::sqrt(0.625)));
  CHECK(summaries.front().ensemble_folds == kFolds);
  CHECK(summaries.front().ensemble_members == kSeeds);
  const Document d = build_sweep_report(input);
  const Table& t = first<Table>(section(d, "Architectures"));
  REQUIRE(t.columns.size() == 1 + 1 + 2 * 2 * 2 + 2 + 2);
  CHECK(t.columns[11].header == "Ensemble");
  CHECK(t.columns[11].group == t.columns[10].group);
  for (std::size_t r = 0; r < 8; ++r) {
    INFO(t.rows[r][0].text);
    CHECK(*t.rows[r][11].value == Approx(*t.rows[r][10].value + 1.0));
    CHECK(t.rows[r][11].bold == (r == 0));
  }
  // Baselines have no ensemble.
  for (std::size_t r = 8; r < t.rows.size(); ++r) CHECK_FALSE(t.rows[r][11].value);
  bool explained = false;
  for (const auto& note : t.notes)
    explained = explained || note.find("held-out") != std::string::npos;
  CHECK(explained);
  // An ensemble whose metrics lack the rank horizon is an error, not a silent gap.
  SweepReportInput broken = input;
  broken.ensembles[0].metrics.erase("5");
  CHECK_THROWS_WITH(build_sweep_report(broken), Catch::Contains("seed ensemble"));
}

TEST_CASE("a per-mission sweep's report has the transfer table", "[reports][sweep]") {
  const Document d = build_sweep_report(synthetic_sweep_with_ensembles());
  const Table& t = first<Table>(section(d, "Transfer between missions"));
  REQUIRE(t.columns.size() == 4);
  CHECK(t.columns[3].header == "lake<script>_2");
  CHECK(t.columns[3].group == "scored on");
  REQUIRE(t.rows.size() == 2);
  CHECK(t.rows[0][1].text == "P=2 Q=1 hidden=8");
  CHECK(*t.rows[0][2].value == 70.5);
  CHECK(*t.rows[1][3].value == 60.125);
  CHECK(t.rows[0][2].bold);  // fit: higher is better, column by column
  CHECK(t.rows[1][3].bold);
  CHECK_FALSE(t.rows[1][2].bold);
  // Without a transfer table there is no such section.
  const Document plain = build_sweep_report(synthetic_sweep());
  for (const auto& s : plain.sections) CHECK(s.title != "Transfer between missions");
}

TEST_CASE("the best configuration is compared with each other one over (fold, seed) pairs",
          "[reports][sweep][statistics]") {
  const SweepReportInput input = synthetic_sweep();
  const Document d = build_sweep_report(input);
  const Table& t = first<Table>(section(d, "Statistical comparison"));
  REQUIRE(t.rows.size() == 7);
  const auto summaries = summarize_configurations(input);
  // Recompute every test from the generator's pairs, in the table's row order.
  const auto all = architectures();
  auto find = [&](const std::string& label) {
    return *std::find_if(all.begin(), all.end(), [&](const auto& a) { return a.label() == label; });
  };
  const Architecture best = find("P=2 Q=1 hidden=8");
  std::vector<double> p;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const Architecture other = find(summaries[i + 1].configuration);
    CHECK(t.rows[i][0].text == other.label());
    std::vector<double> a;
    std::vector<double> b;
    for (int fold = 0; fold < kFolds; ++fold) {
      for (int seed = 1; seed <= kSeeds; ++seed) {
        a.push_back(best.base() - 2.5 + noise(best, fold, seed));
        b.push_back(other.base() - 2.5 + noise(other, fold, seed));
      }
    }
    const WilcoxonResult expected = wilcoxon_signed_rank(a, b);
    CHECK(*t.rows[i][1].value == 10.0);
    CHECK(*t.rows[i][4].value == expected.w_plus);
    p.push_back(expected.p_value);
    if (t.rows[i][6].value) CHECK(*t.rows[i][6].value == Approx(expected.p_value));
    CHECK(t.rows[i][8].text.rfind("exact", 0) == 0);
  }
  // The clearly worse architectures lose in all ten pairs: exact p = 2/1024.
  CHECK(*t.rows.back()[6].value == Approx(2.0 / 1024.0));
  const auto holm = holm_adjust(p);
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    if (t.rows[i][7].value) CHECK(*t.rows[i][7].value == Approx(holm[i]));
  }
}

TEST_CASE("heatmaps over P x Q per hidden size, the Pareto front and learning curves",
          "[reports][sweep]") {
  const SweepReportInput input = synthetic_sweep();
  const Document d = build_sweep_report(input);
  const Figure& heatmaps = first<Figure>(section(d, "Accuracy over P and Q"));
  REQUIRE(heatmaps.panels.size() == 2);
  const auto& h8 = std::get<Heatmap>(heatmaps.panels[1]);
  CHECK(h8.title == "hidden = 8");
  CHECK(h8.y_labels == std::vector<std::string>{"1", "2"});
  CHECK(h8.x_labels == std::vector<std::string>{"0", "1"});
  CHECK(h8.values[1][1] == Approx(73.0 - 2.5));  // P=2, Q=1
  CHECK(h8.values[0][0] == Approx(40 + 10 + 8 - 2.5));

  const Figure& pareto = first<Figure>(section(d, "Accuracy against size"));
  const auto& plot = std::get<XYPlot>(pareto.panels[0]);
  REQUIRE(plot.series.size() == 2);
  // The front by brute force: no other architecture with fewer-or-equal parameters and a
  // higher-or-equal score, one of them strict.
  const auto all = architectures();
  std::vector<double> expected;
  for (const auto& a : all) {
    bool dominated = false;
    for (const auto& b : all) {
      const bool no_worse = b.parameters() <= a.parameters() && b.base() >= a.base();
      const bool better = b.parameters() < a.parameters() || b.base() > a.base();
      dominated = dominated || (no_worse && better);
    }
    if (!dominated) expected.push_back(static_cast<double>(a.parameters()));
  }
  std::sort(expected.begin(), expected.end());
  CHECK(plot.series[1].x == expected);
  // Hold and ARX as lines; the training mean (fit -10, far below every configuration's 47.5 to
  // 70.5) would squash the points into a strip: it is named in the caption instead.
  REQUIRE(plot.references.size() == 2);
  CHECK(plot.references[0].label == "hold");
  CHECK(plot.references[1].label == "ARX");
  CHECK(pareto.caption.find("off the scale and not drawn: training mean -10.0") !=
        std::string::npos);

  const Figure& curves = first<Figure>(section(d, "Learning curves"));
  const auto& curve_plot = std::get<XYPlot>(curves.panels[0]);
  CHECK(curve_plot.series.size() == 6);  // 3 configurations x (training, validation)
  CHECK(curve_plot.series[0].label == "P=2 Q=1 hidden=8 training");
  CHECK(curve_plot.y.log);
  CHECK(d.sections.back().title == "Provenance");
}

TEST_CASE("a sweep report is written in every format to a folder", "[reports][sweep][writers]") {
  const Document d = build_sweep_report(synthetic_sweep());
  test::TempDir dir;
  write_report(d, dir.path(), parse_formats("all"));
  for (const char* file :
       {"report.html", "report.pdf", "report.md", "report.tex", "tables/architectures.tex",
        "tables/wilcoxon.tex", "csv/architectures.csv", "csv/wilcoxon.csv", "csv/provenance.csv",
        "figures/heatmaps.png", "figures/pareto.pdf", "figures/learning-curves.png"}) {
    INFO(file);
    CHECK(std::filesystem::exists(dir / file));
  }
  const std::string html = test::read_file(dir / "report.html");
  CHECK(html.find("<strong>73.0 \u00b1 0.7</strong>") != std::string::npos);
  for (const char* figure : {"heatmaps", "pareto", "learning-curves"}) {
    const QImage png =
        test::decode_png(test::read_file(dir / (std::string("figures/") + figure + ".png")));
    INFO(figure);
    REQUIRE_FALSE(png.isNull());
    CHECK(test::ink_fraction(png) > 0.03);
  }
}

TEST_CASE("a trial without a listed horizon is reported, not skipped", "[reports][sweep]") {
  SweepReportInput input = synthetic_sweep();
  input.trials[3].metrics.erase("inf");
  CHECK_THROWS_WITH(build_sweep_report(input), Catch::Contains("horizon inf"));
  SweepReportOptions options;
  options.rank_metric = "accuracy";
  CHECK_THROWS_WITH(build_sweep_report(synthetic_sweep(), options), Catch::Contains("accuracy"));
}

TEST_CASE("equal scores share a rank in the report, as in sweep results (1, 2, 3, 3, 5)",
          "[reports][sweep][rank]") {
  // A ninth configuration whose trials score exactly as P=2 Q=1 hidden=4's (base 65, third).
  SweepReportInput input = synthetic_sweep();
  const std::size_t n = input.trials.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (input.trials[i].configuration != "P=2 Q=1 hidden=4") continue;
    TrialResult copy = input.trials[i];
    copy.configuration = "P=2 Q=1 hidden=4 (again)";
    input.trials.push_back(copy);
  }
  const auto summaries = summarize_configurations(input);
  REQUIRE(summaries.size() == 9);
  std::vector<int> ranks;
  for (const auto& s : summaries) ranks.push_back(s.rank);
  // Before, the report already shared ranks; sweep results numbered them 3 and 4.
  CHECK(ranks == std::vector<int>{1, 2, 3, 3, 5, 6, 7, 8, 9});
  CHECK(summaries[2].configuration == "P=2 Q=1 hidden=4");  // the first of the tie first
  CHECK(summaries[3].configuration == "P=2 Q=1 hidden=4 (again)");
  CHECK(summaries[2].score == summaries[3].score);
  const Table& t = first<Table>(section(build_sweep_report(input), "Architectures"));
  CHECK(*t.rows[2].back().value == 3.0);
  CHECK(*t.rows[3].back().value == 3.0);
  CHECK(*t.rows[4].back().value == 5.0);
}

TEST_CASE("a lower-better rank metric ranks the lowest first and the unranked last",
          "[reports][sweep][rank]") {
  SweepReportOptions options;
  options.rank_metric = "rmse";
  SweepReportInput input = synthetic_sweep();
  // The worst configuration by fit (P=1 Q=0 hidden=4, base 50) gets one trial without a number.
  for (auto& trial : input.trials) {
    if (trial.configuration == "P=1 Q=0 hidden=4") {
      trial.metrics["5"]["depth"].rmse = std::nan("");
      break;
    }
  }
  const auto summaries = summarize_configurations(input, options);
  REQUIRE(summaries.size() == 8);
  // RMSE falls as fit rises: the order of the fit ranking, lowest RMSE first.
  CHECK(summaries.front().configuration == "P=2 Q=1 hidden=8");
  for (std::size_t i = 0; i + 1 < 7; ++i) {
    CHECK(summaries[i].rank == static_cast<int>(i + 1));
    CHECK(summaries[i].score < summaries[i + 1].score);
  }
  CHECK(summaries.back().configuration == "P=1 Q=0 hidden=4");
  CHECK(summaries.back().rank == 0);
  CHECK(std::isnan(summaries.back().score));
  const Table& t = first<Table>(section(build_sweep_report(input, options), "Architectures"));
  CHECK(t.rows[7].back().text == "\u2014");
  CHECK_FALSE(t.rows[7].back().value.has_value());
}
