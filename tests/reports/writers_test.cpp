// Each format's structure: rows, bold best, mean ± std, escaping, file names inside the folder.
#include <QImage>
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <catch2/catch.hpp>

#include "anemone/reports/writers.hpp"
#include "anemone/schema/error.hpp"
#include "image_checks.hpp"
#include "report_fixtures.hpp"
#include "support.hpp"

using namespace anemone;
using namespace anemone::reports;

namespace {

Document bolded_document() {
  Document document = test::sample_document();
  auto& table = std::get<Table>(document.sections[0].blocks[1]);
  bold_best(table, 1, Better::Higher);
  bold_best(table, 2, Better::Lower);
  return document;
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + what.size()))
    ++n;
  return n;
}

std::string between(const std::string& text, const std::string& from, const std::string& to) {
  const auto begin = text.find(from);
  REQUIRE(begin != std::string::npos);
  const auto end = text.find(to, begin);
  REQUIRE(end != std::string::npos);
  return text.substr(begin, end - begin);
}

// RFC 4180 records of a whole file (quoted fields may hold commas, quotes and line breaks).
std::vector<std::vector<std::string>> parse_csv(const std::string& text) {
  std::vector<std::vector<std::string>> records(1, std::vector<std::string>(1));
  bool quoted = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
        records.back().back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        records.back().back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      records.back().emplace_back();
    } else if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') {
      records.emplace_back(1);
      ++i;
    } else {
      records.back().back() += c;
    }
  }
  if (records.back().size() == 1 && records.back()[0].empty()) records.pop_back();
  return records;
}

}  // namespace

TEST_CASE("formats parse from a comma-separated list, all by default", "[reports][writers]") {
  CHECK(parse_formats("html, pdf") == std::vector<Format>{Format::Html, Format::Pdf});
  CHECK(parse_formats("").size() == 5);
  CHECK(parse_formats("all").size() == 5);
  CHECK(parse_formats("md,md,csv") == std::vector<Format>{Format::Markdown, Format::Csv});
  CHECK_THROWS_WITH(parse_formats("html,docx"), Catch::Contains("docx") && Catch::Contains("tex"));
}

TEST_CASE("slugs keep file names inside the output folder", "[reports][writers]") {
  CHECK(slug("Depth (m) #1") == "depth-m-1");
  CHECK(slug("../../etc/passwd") == "etc-passwd");
  CHECK(slug("") == "item");
  test::TempDir dir;
  FolderSink sink(dir.path());
  CHECK_THROWS_AS(sink.write("../outside.txt", "x"), Error);
  CHECK_THROWS_AS(sink.write("/tmp/outside.txt", "x"), Error);
  sink.write("sub/inside.txt", "x");
  CHECK(test::read_file(dir / "sub/inside.txt") == "x");
}

TEST_CASE("the HTML report is one self-contained file with inline SVG and escaped strings",
          "[reports][writers][html]") {
  test::TempDir dir;
  write_report(bolded_document(), dir.path(), {Format::Html});
  const std::string html = test::read_file(dir / "report.html");
  CHECK(html.rfind("<!DOCTYPE html>", 0) == 0);
  CHECK(html.find("<script") == std::string::npos);
  CHECK(html.find("&lt;script&gt;alert(1)&lt;/script&gt;") != std::string::npos);
  CHECK(html.find("<link") == std::string::npos);
  CHECK(html.find("src=") == std::string::npos);
  CHECK(count(html, "<svg") == 1);
  CHECK(html.find("<?xml") == std::string::npos);
  const std::string body = between(html, "<tbody>", "</tbody>");
  CHECK(count(body, "<tr>") == 3);
  CHECK(body.find("71.25 \u00b1 2.50") != std::string::npos);
  CHECK(body.find("<strong>80.50 \u00b1 1.25</strong>") != std::string::npos);
  CHECK(body.find("<strong>0.0333 \u00b1 0.0020</strong>") != std::string::npos);
  CHECK(body.find("<strong>71.25") == std::string::npos);
  CHECK(body.find("hold<sup>\u2020</sup>") != std::string::npos);
  CHECK(html.find("colspan=\"2\">horizon 5 s</th>") != std::string::npos);
  // The provenance section ends the report.
  CHECK(html.rfind("<h2>Provenance</h2>") > html.find("<h2>Results &amp; more</h2>"));
}

TEST_CASE("the Markdown report has pipe tables and PNG figures beside it",
          "[reports][writers][markdown]") {
  test::TempDir dir;
  write_report(bolded_document(), dir.path(), {Format::Markdown});
  const std::string md = test::read_file(dir / "report.md");
  CHECK(
      md.find(
          "| Configuration | horizon 5 s: fit depth \\[%\\] | horizon 5 s: RMSE depth \\[m\\] |") !=
      std::string::npos);
  CHECK(md.find("| a\\|b, \"c\" |") != std::string::npos);
  CHECK(md.find("P=1 Q=0 tau\\_x") != std::string::npos);
  CHECK(md.find("**80.50 \u00b1 1.25**") != std::string::npos);
  CHECK(md.find("\\<script\\>") != std::string::npos);
  // "&" is escaped: a name holding "&amp;" is not read as an entity reference.
  CHECK(md.find("## Results \\& more") != std::string::npos);
  CHECK(md.find("![Depth of \\<script\\> over time](figures/depth-trace.png)") !=
        std::string::npos);
  const QImage png = test::decode_png(test::read_file(dir / "figures/depth-trace.png"));
  REQUIRE_FALSE(png.isNull());
  CHECK(test::ink_fraction(png) > 0.05);
}

TEST_CASE("LaTeX fragments use booktabs and siunitx, escape specials and keep bold aligned",
          "[reports][writers][latex]") {
  test::TempDir dir;
  write_report(bolded_document(), dir.path(), {Format::Latex});
  const std::string tex = test::read_file(dir / "tables/scores-script-x_1.tex");
  CHECK(tex.rfind("% Needs \\usepackage{booktabs,siunitx,etoolbox}", 0) == 0);
  CHECK(tex.find("\\documentclass") == std::string::npos);
  CHECK(tex.find("\\sisetup") == std::string::npos);
  CHECK(tex.find("\\toprule") < tex.find("\\midrule"));
  CHECK(tex.find("\\midrule") < tex.find("\\bottomrule"));
  // fit: -3.50 .. 80.50 -> one sign, two integer digits, two decimals; mean and std in two
  // aligned S columns around \pm.
  CHECK(tex.find("S[table-format=-2.2,detect-weight=true,mode=text]@{\\,$\\pm$\\,}"
                 "S[table-format=1.2,") != std::string::npos);
  CHECK(tex.find("\\bfseries 80.50 & \\bfseries 1.25") != std::string::npos);
  CHECK(tex.find("P=1 Q=0 tau\\_x") != std::string::npos);
  CHECK(tex.find("a\\textbar{}b") != std::string::npos);
  CHECK(tex.find("hold\\textsuperscript{\\textdagger}") != std::string::npos);
  CHECK(tex.find("{--}") != std::string::npos);  // NaN braced
  CHECK(tex.find("\\multicolumn{4}{c}{horizon 5 s}") != std::string::npos);
  CHECK(tex.find("\\cmidrule(lr){2-5}") != std::string::npos);
  // Three data rows, each with the full count of cells (1 + 2 + 2 + 1 physical columns).
  const std::string rows = between(tex, "\\midrule", "\\bottomrule");
  CHECK(count(rows, "\\\\") == 3);
  CHECK(count(rows, " & ") == 3 * 5);
  std::string unescaped = tex;
  for (const char* escaped : {"\\{", "\\}"}) {
    for (auto at = unescaped.find(escaped); at != std::string::npos; at = unescaped.find(escaped))
      unescaped.erase(at, 2);
  }
  CHECK(std::count(unescaped.begin(), unescaped.end(), '{') ==
        std::count(unescaped.begin(), unescaped.end(), '}'));

  const std::string report = test::read_file(dir / "report.tex");
  CHECK(report.find("\\documentclass") != std::string::npos);
  CHECK(report.find("\\input{tables/scores-script-x_1.tex}") != std::string::npos);
  CHECK(report.find("\\input{figures/depth-trace.tex}") != std::string::npos);
  CHECK(test::read_file(dir / "figures/depth-trace.tex").find("\\includegraphics") !=
        std::string::npos);
  CHECK(test::read_file(dir / "figures/depth-trace.pdf").rfind("%PDF-", 0) == 0);
}

TEST_CASE("CSV files are RFC 4180, one per table, mean and std in separate columns",
          "[reports][writers][csv]") {
  test::TempDir dir;
  write_report(bolded_document(), dir.path(), {Format::Csv});
  const std::string text = test::read_file(dir / "csv/scores-script-x_1.csv");
  const auto records = parse_csv(text);
  REQUIRE(records.size() == 4);
  for (const auto& record : records) CHECK(record.size() == 6);
  CHECK(records[0][1] == "horizon 5 s fit depth [%] mean");
  CHECK(records[0][2] == "horizon 5 s fit depth [%] std");
  CHECK(records[2][0] == "a|b, \"c\"");
  CHECK(records[1][1] == "71.25");
  CHECK(records[1][2] == "2.5");
  CHECK(records[2][5] == "1234.5");
  CHECK(records[3][3] == "nan");
  CHECK(std::filesystem::exists(dir / "csv/provenance.csv"));
}

TEST_CASE("two tables with the same id get distinct files", "[reports][writers]") {
  Document document;
  Section section{"s", {}};
  section.blocks.emplace_back(test::sample_table());
  section.blocks.emplace_back(test::sample_table());
  document.sections.push_back(section);
  test::TempDir dir;
  write_report(document, dir.path(), {Format::Csv});
  CHECK(std::filesystem::exists(dir / "csv/scores-script-x_1.csv"));
  CHECK(std::filesystem::exists(dir / "csv/scores-script-x_1-2.csv"));
}

TEST_CASE("the PDF report is paginated A4 that poppler renders", "[reports][writers][pdf]") {
  test::TempDir dir;
  write_report(bolded_document(), dir.path(), {Format::Pdf});
  const std::string pdf = test::read_file(dir / "report.pdf");
  REQUIRE(pdf.rfind("%PDF-", 0) == 0);
  if (!test::have_pdftoppm()) {
    WARN("pdftoppm not installed (poppler-utils): the PDF is not rasterized");
    return;
  }
  REQUIRE(test::pdf_to_png(dir / "report.pdf", dir / "page"));
  const QImage page(QString::fromStdString((dir / "page.png").string()));
  REQUIRE_FALSE(page.isNull());
  CHECK(std::abs(page.width() - 595.28 * 60.0 / 72.0) <= 1.0);  // A4, rounded by poppler
  CHECK(std::abs(page.height() - 841.89 * 60.0 / 72.0) <= 1.0);
  CHECK(test::ink_fraction(page) > 0.02);
}
