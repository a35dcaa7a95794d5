#include "anemone/reports/writers.hpp"

#include <set>

#include "anemone/logger/export.hpp"
#include "anemone/schema/error.hpp"
#include "writer_support.hpp"

namespace anemone::reports {

namespace detail {

Stems::Stems(const Document& document) {
  std::set<std::string> used;
  auto add = [&](const void* object, const std::string& id) {
    const std::string base = slug(id);
    std::string stem = base;
    for (int n = 2; used.count(stem) != 0; ++n) stem = base + "-" + std::to_string(n);
    used.insert(stem);
    stems_[object] = stem;
  };
  for (const auto& section : document.sections) {
    for (const auto& block : section.blocks) {
      if (const auto* table = std::get_if<Table>(&block)) add(table, table->id);
      if (const auto* figure = std::get_if<Figure>(&block)) add(figure, figure->id);
    }
  }
}

const std::string& Stems::of(const void* table_or_figure) const {
  return stems_.at(table_or_figure);
}

std::vector<std::pair<std::string, int>> column_groups(const Table& table) {
  std::vector<std::pair<std::string, int>> groups;
  bool any = false;
  for (const auto& column : table.columns) {
    any = any || !column.group.empty();
    if (!groups.empty() && groups.back().first == column.group) {
      ++groups.back().second;
    } else {
      groups.emplace_back(column.group, 1);
    }
  }
  if (!any) groups.clear();
  return groups;
}

bool column_has_spread(const Table& table, std::size_t column) {
  for (const auto& row : table.rows) {
    if (column < row.size() && row[column].value && row[column].spread) return true;
  }
  return false;
}

}  // namespace detail

std::string to_string(Format format) {
  switch (format) {
    case Format::Html:
      return "html";
    case Format::Markdown:
      return "md";
    case Format::Latex:
      return "tex";
    case Format::Csv:
      return "csv";
    case Format::Pdf:
      return "pdf";
  }
  return "?";
}

std::vector<Format> parse_formats(std::string_view list) {
  std::vector<Format> all = {Format::Html, Format::Pdf, Format::Markdown, Format::Latex,
                             Format::Csv};
  std::vector<Format> formats;
  std::size_t start = 0;
  while (start <= list.size()) {
    std::size_t end = list.find(',', start);
    if (end == std::string_view::npos) end = list.size();
    std::string_view item = list.substr(start, end - start);
    while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
    while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
    if (item == "all") return all;
    if (!item.empty()) {
      bool found = false;
      for (Format f : all) {
        if (item == to_string(f)) {
          found = true;
          bool seen = false;
          for (Format g : formats) seen = seen || g == f;
          if (!seen) formats.push_back(f);
        }
      }
      if (!found) {
        throw Error("unknown report format '" + std::string(item) +
                    "' (expected a comma-separated list of html, pdf, md, tex, csv, or all)");
      }
    }
    start = end + 1;
  }
  return formats.empty() ? all : formats;
}

FolderSink::FolderSink(std::filesystem::path folder) : folder_(std::move(folder)) {}

void FolderSink::write(const std::string& name, std::string_view bytes) {
  const std::filesystem::path relative(name);
  if (name.empty() || relative.is_absolute()) throw Error("bad report file name '" + name + "'");
  for (const auto& part : relative) {
    if (part == "..") throw Error("report file name '" + name + "' leaves the output folder");
  }
  const std::filesystem::path path = folder_ / relative;
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  if (ec) throw Error("cannot create " + path.parent_path().string() + ": " + ec.message());
  logger::write_output(path, [&](std::ostream& out) -> std::int64_t {
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    return static_cast<std::int64_t>(bytes.size());
  });
}

std::unique_ptr<Writer> make_writer(Format format) {
  switch (format) {
    case Format::Html:
      return detail::make_html_writer();
    case Format::Markdown:
      return detail::make_markdown_writer();
    case Format::Latex:
      return detail::make_latex_writer();
    case Format::Csv:
      return detail::make_csv_writer();
    case Format::Pdf:
      return detail::make_pdf_writer();
  }
  throw Error("unknown report format");
}

void write_report(const Document& document, const std::filesystem::path& folder,
                  const std::vector<Format>& formats) {
  FolderSink sink(folder);
  for (Format format : formats) make_writer(format)->write(document, sink);
}

}  // namespace anemone::reports
