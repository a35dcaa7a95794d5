// HTML: one self-contained file, figures as inline <svg>, no script, no external resource.
#include <sstream>

#include "anemone/reports/render.hpp"
#include "writer_support.hpp"

namespace anemone::reports::detail {
namespace {

constexpr const char* kStyle = R"(body{font-family:"DejaVu Sans",Verdana,sans-serif;max-width:64em;
margin:2em auto;padding:0 1em;color:#111;line-height:1.45}
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #bbb}
table{border-collapse:collapse;margin:.6em 0 .3em;font-size:.88em}
caption{caption-side:top;text-align:left;padding-bottom:.4em}
thead{border-top:2px solid #000;border-bottom:1px solid #000}tbody{border-bottom:2px solid #000}
th,td{padding:.15em .6em;vertical-align:bottom}th.group{border-bottom:1px solid #666}
td.num,th.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
td.text,th.text{text-align:left}td.text:first-child{white-space:nowrap}
.wide{overflow-x:auto}.notes{font-size:.85em;color:#333;margin:0 0 1.2em}
figure{margin:1.2em 0}figure svg{max-width:100%;height:auto}figcaption{font-size:.9em}
pre{background:#f5f5f5;padding:.6em;overflow-x:auto;font-size:.85em})";

std::string cell_html(const Cell& cell) {
  std::string text = escape_html(format_cell(cell));
  if (cell.flagged) text += "<sup>\u2020</sup>";
  if (cell.bold) text = "<strong>" + text + "</strong>";
  return text;
}

void write_table(std::ostream& out, const Table& table) {
  // A table wider than the page scrolls on its own (no script), the page keeps its width.
  out << "<div class=\"wide\">\n<table>\n";
  if (!table.caption.empty()) out << "<caption>" << escape_html(table.caption) << "</caption>\n";
  out << "<thead>\n";
  const auto groups = column_groups(table);
  if (!groups.empty()) {
    out << "<tr>";
    for (const auto& [group, span] : groups) {
      out << "<th" << (group.empty() ? "" : " class=\"group\"") << " colspan=\"" << span << "\">"
          << escape_html(group) << "</th>";
    }
    out << "</tr>\n";
  }
  out << "<tr>";
  for (const auto& column : table.columns) {
    out << "<th class=\"" << (column.numeric ? "num" : "text") << "\">"
        << escape_html(header_with_unit(column)) << "</th>";
  }
  out << "</tr>\n</thead>\n<tbody>\n";
  for (const auto& row : table.rows) {
    out << "<tr>";
    for (std::size_t c = 0; c < table.columns.size(); ++c) {
      const Cell& cell = row.at(c);
      out << "<td class=\"" << (table.columns[c].numeric ? "num" : "text") << "\">"
          << cell_html(cell) << "</td>";
    }
    out << "</tr>\n";
  }
  out << "</tbody>\n</table>\n</div>\n";
  if (!table.notes.empty()) {
    out << "<p class=\"notes\">";
    for (std::size_t i = 0; i < table.notes.size(); ++i)
      out << (i ? "<br>" : "") << escape_html(table.notes[i]);
    out << "</p>\n";
  }
}

// QSvgGenerator writes a standalone file; inline it from the <svg> element on.
std::string inline_svg(const Figure& figure) {
  std::string svg = render_svg(figure);
  const auto start = svg.find("<svg");
  return start == std::string::npos ? svg : svg.substr(start);
}

class HtmlWriter final : public Writer {
 public:
  Format format() const override { return Format::Html; }
  void write(const Document& document, FileSink& sink) const override {
    std::ostringstream out;
    out << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        << "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        << "<title>" << escape_html(document.title) << "</title>\n<style>" << kStyle
        << "</style>\n</head>\n<body>\n<h1>" << escape_html(document.title) << "</h1>\n";
    for (const auto& section : document.sections) {
      out << "<section>\n<h2>" << escape_html(section.title) << "</h2>\n";
      for (const auto& block : section.blocks) {
        if (const auto* p = std::get_if<Paragraph>(&block)) {
          out << (p->preformatted ? "<pre>" : "<p>") << escape_html(p->text)
              << (p->preformatted ? "</pre>\n" : "</p>\n");
        } else if (const auto* table = std::get_if<Table>(&block)) {
          write_table(out, *table);
        } else {
          const auto& figure = std::get<Figure>(block);
          out << "<figure>\n"
              << inline_svg(figure) << "\n<figcaption>" << escape_html(figure.caption)
              << "</figcaption>\n</figure>\n";
        }
      }
      out << "</section>\n";
    }
    out << "</body>\n</html>\n";
    sink.write("report.html", out.str());
  }
};

}  // namespace

std::unique_ptr<Writer> make_html_writer() { return std::make_unique<HtmlWriter>(); }

}  // namespace anemone::reports::detail
