// Markdown: report.md with pipe tables, figures as PNG files in figures/ beside it.
#include <sstream>

#include "anemone/reports/render.hpp"
#include "writer_support.hpp"

namespace anemone::reports::detail {
namespace {

// A header that carries its group, since pipe tables have a single header row.
std::string full_header(const Column& column) {
  std::string header = header_with_unit(column);
  return column.group.empty() ? header : column.group + ": " + header;
}

void write_table(std::ostream& out, const Table& table) {
  if (!table.caption.empty()) out << "**" << escape_markdown(table.caption) << "**\n\n";
  out << "|";
  for (const auto& column : table.columns)
    out << ' ' << escape_markdown(full_header(column)) << " |";
  out << "\n|";
  for (const auto& column : table.columns) out << (column.numeric ? " ---: |" : " :--- |");
  out << '\n';
  for (const auto& row : table.rows) {
    out << "|";
    for (std::size_t c = 0; c < table.columns.size(); ++c) {
      const Cell& cell = row.at(c);
      std::string text = escape_markdown(format_cell(cell));
      if (cell.flagged) text += " \u2020";
      if (cell.bold && !text.empty()) text.insert(0, "**").append("**");
      out << ' ' << text << " |";
    }
    out << '\n';
  }
  out << '\n';
  for (const auto& note : table.notes) out << "*" << escape_markdown(note) << "*  \n";
  if (!table.notes.empty()) out << '\n';
}

class MarkdownWriter final : public Writer {
 public:
  Format format() const override { return Format::Markdown; }
  void write(const Document& document, FileSink& sink) const override {
    const Stems stems(document);
    std::ostringstream out;
    out << "# " << escape_markdown(document.title) << "\n\n";
    for (const auto& section : document.sections) {
      out << "## " << escape_markdown(section.title) << "\n\n";
      for (const auto& block : section.blocks) {
        if (const auto* p = std::get_if<Paragraph>(&block)) {
          if (p->preformatted) {
            // A fence longer than any backtick run inside keeps the text verbatim.
            std::string fence = "```";
            while (p->text.find(fence) != std::string::npos) fence += '`';
            out << fence << '\n' << p->text << '\n' << fence << "\n\n";
          } else {
            out << escape_markdown(p->text) << "\n\n";
          }
        } else if (const auto* table = std::get_if<Table>(&block)) {
          write_table(out, *table);
        } else {
          const auto& figure = std::get<Figure>(block);
          const std::string file = "figures/" + stems.of(&figure) + ".png";
          sink.write(file, render_png(figure));
          out << "![" << escape_markdown(figure.caption) << "](" << file << ")\n\n*"
              << escape_markdown(figure.caption) << "*\n\n";
        }
      }
    }
    sink.write("report.md", out.str());
  }
};

}  // namespace

std::unique_ptr<Writer> make_markdown_writer() { return std::make_unique<MarkdownWriter>(); }

}  // namespace anemone::reports::detail
