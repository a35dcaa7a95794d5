// Reports read with the real tools: the LaTeX compiles with pdflatex (report.tex, and every
// fragment alone in a document that loads just the six packages fragments may name), the HTML
// renders in headless Chromium, the PDF in poppler. Missing tools skip with a message naming the
// package (scripts/packages.txt installs them; CI runs these).
#include <QColor>
#include <QImage>
#include <filesystem>

#include <catch2/catch.hpp>

#include "anemone/reports/sweep_report.hpp"
#include "anemone/reports/writers.hpp"
#include "external_tools.hpp"
#include "image_checks.hpp"
#include "report_fixtures.hpp"
#include "support.hpp"
#include "sweep_fixture.hpp"

using namespace anemone;
using namespace anemone::reports;

namespace {

const std::set<std::string> kAllowedPackages = {"booktabs", "siunitx",  "graphicx",
                                                "xcolor",   "etoolbox", "multirow"};

// The documents every tool must read: the sweep report with ensembles and a transfer table, and
// the sample document whose strings need escaping in every format (<script>, _, |, %, &).
std::vector<std::pair<std::string, Document>> documents() {
  return {{"sweep", build_sweep_report(test::sweep_fixture::synthetic_sweep_with_ensembles())},
          {"escaping", test::sample_document()}};
}

std::vector<std::filesystem::path> fragments(const std::filesystem::path& folder) {
  std::vector<std::filesystem::path> out;
  for (const char* sub : {"tables", "figures"}) {
    if (!std::filesystem::exists(folder / sub)) continue;
    for (const auto& e : std::filesystem::directory_iterator(folder / sub)) {
      if (e.path().extension() == ".tex") out.push_back(e.path());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST_CASE("report.tex and every LaTeX fragment compile with pdflatex", "[reports][tools][latex]") {
  if (!test::have_tool("pdflatex")) {
    WARN(
        "pdflatex not installed (texlive-latex-recommended, texlive-latex-extra, "
        "texlive-science): the LaTeX is not compiled");
    return;
  }
  for (const auto& [name, document] : documents()) {
    INFO(name);
    test::TempDir dir;
    write_report(document, dir.path(), {Format::Latex});
    std::string log;
    CHECK(test::pdflatex(dir.path(), "report.tex", log));
    INFO(log);
    CHECK(log.empty());
    // The compiled report shows its tables and figures: pages with ink on them.
    if (test::have_tool("pdftoppm")) {
      test::TempDir pages_dir;
      const auto pages = test::pdf_pages(dir / "report.pdf", pages_dir.path());
      REQUIRE_FALSE(pages.empty());
      for (const auto& page : pages) CHECK(test::ink_above_footer(page) > 10);
    }
    const auto list = fragments(dir.path());
    REQUIRE(list.size() >= 2);
    for (const auto& fragment : list) {
      const std::string relative = std::filesystem::relative(fragment, dir.path()).string();
      INFO(relative);
      const std::string text = test::read_file(fragment);
      const auto packages = test::fragment_packages(text);
      CHECK_FALSE(packages.empty());
      for (const auto& p : packages) {
        INFO(p);
        CHECK(kAllowedPackages.count(p) == 1);
      }
      const std::string stem =
          "minimal-" + fragment.stem().string() + "-" + fragment.parent_path().filename().string();
      test::write_file(dir / (stem + ".tex"), test::minimal_document(relative));
      std::string fragment_log;
      CHECK(test::pdflatex(dir.path(), stem + ".tex", fragment_log));
      INFO(fragment_log);
      CHECK(fragment_log.empty());
    }
  }
}

TEST_CASE("the HTML report renders in headless Chromium to a page with its figures",
          "[reports][tools][html]") {
  if (!test::have_tool("chromium")) {
    WARN("chromium not installed: the HTML is not rendered in a browser");
    return;
  }
  for (const auto& [name, document] : documents()) {
    INFO(name);
    test::TempDir dir;
    write_report(document, dir.path(), {Format::Html});
    test::TempDir profile;
    const auto png = dir / "screenshot.png";
    REQUIRE(test::chromium_screenshot(dir / "report.html", png, 1000, 4000, profile.path()));
    const QImage image = test::decode_png(test::read_file(png));
    REQUIRE_FALSE(image.isNull());
    CHECK(image.width() == 1000);
    // Text, rules and figures: more than a blank page's ink, and the figures' own colours (the
    // inline SVG drawn): the Okabe-Ito blue and vermilion of the lines.
    CHECK(test::ink_fraction(image) > 0.03);
    CHECK(test::pixels_near(image, QColor(0x00, 0x72, 0xB2), 20) +
              test::pixels_near(image, QColor(0xD5, 0x5E, 0x00), 20) >
          200);
  }
}

TEST_CASE("every page of the PDF report renders in poppler", "[reports][tools][pdf]") {
  if (!test::have_tool("pdftoppm")) {
    WARN("pdftoppm not installed (poppler-utils): the PDF is not rasterized");
    return;
  }
  for (const auto& [name, document] : documents()) {
    INFO(name);
    test::TempDir dir;
    write_report(document, dir.path(), {Format::Pdf});
    test::TempDir pages_dir;
    const auto pages = test::pdf_pages(dir / "report.pdf", pages_dir.path());
    REQUIRE_FALSE(pages.empty());
    // A4, portrait or landscape (a sweep report opens in landscape for its wide table).
    const double ratio =
        static_cast<double>(std::max(pages.front().height(), pages.front().width())) /
        std::min(pages.front().height(), pages.front().width());
    CHECK(ratio == Approx(841.89 / 595.28).epsilon(0.01));
    double ink = 0.0;
    for (const auto& page : pages) {
      REQUIRE_FALSE(page.isNull());
      CHECK(test::ink_above_footer(page) > 10);  // no page with its number alone
      ink += test::ink_fraction(page);
    }
    CHECK(ink / static_cast<double>(pages.size()) > 0.02);
  }
}

TEST_CASE("a table too wide for a portrait page gets a landscape page, then portrait resumes",
          "[reports][tools][pdf]") {
  if (!test::have_tool("pdftoppm")) {
    WARN("pdftoppm not installed (poppler-utils): the PDF is not rasterized");
    return;
  }
  Document document;
  document.title = "Wide";
  Table wide;
  wide.id = "wide";
  wide.caption = "Eighteen numeric columns.";
  wide.columns.push_back({"Configuration", "", "", false});
  for (int c = 0; c < 18; ++c)
    wide.columns.push_back({"RMSE heading " + std::to_string(c), "deg", "horizon 5 s", true});
  for (int r = 0; r < 5; ++r) {
    std::vector<Cell> row = {Cell::label("P=1 Q=3 hidden=32")};
    for (int c = 0; c < 18; ++c) row.push_back(Cell::mean_std(12.5 + r + c, 1.25, 2));
    wide.rows.push_back(std::move(row));
  }
  document.sections.push_back({"Summary", {Paragraph{"Text alone before the wide table."}}});
  document.sections.push_back({"Wide table", {wide}});
  document.sections.push_back({"After", {Paragraph{"Portrait again."}}});
  auto pages_of = [](const Document& d, const test::TempDir& dir, const test::TempDir& pages_dir) {
    write_report(d, dir.path(), {Format::Pdf});
    return test::pdf_pages(dir / "report.pdf", pages_dir.path());
  };
  auto landscape = [](const QImage& page) { return page.width() > page.height(); };
  {
    // Only text before it: the document opens in landscape, no nearly empty first page.
    test::TempDir dir;
    test::TempDir pages_dir;
    const auto pages = pages_of(document, dir, pages_dir);
    REQUIRE(pages.size() == 2);
    CHECK(landscape(pages[0]));
    CHECK_FALSE(landscape(pages[1]));
    for (const auto& page : pages) CHECK(test::ink_above_footer(page) > 10);
  }
  {
    // After a portrait table: the wide one turns to a landscape page with its heading.
    document.sections[0].blocks.emplace_back(test::sample_table());
    test::TempDir dir;
    test::TempDir pages_dir;
    const auto pages = pages_of(document, dir, pages_dir);
    REQUIRE(pages.size() == 3);
    CHECK_FALSE(landscape(pages[0]));
    CHECK(landscape(pages[1]));
    CHECK_FALSE(landscape(pages[2]));
    for (const auto& page : pages) CHECK(test::ink_above_footer(page) > 10);
  }
}
