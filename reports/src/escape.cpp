// Escaping for each output format, and the slugs that turn stored strings into file names.
#include <string>
#include <string_view>

#include "anemone/logger/export.hpp"
#include "anemone/reports/writers.hpp"

namespace anemone::reports {

std::string escape_html(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

namespace {

// The non-ASCII characters the reports write themselves, as commands that need no package and
// no font encoding (a fragment compiles in a document without fontenc or inputenc options).
struct LatexSymbol {
  std::string_view utf8;
  std::string_view latex;
};
constexpr LatexSymbol kLatexSymbols[] = {
    {"\u2212", "\\ensuremath{-}"},       {"\u00b1", "\\ensuremath{\\pm}"},
    {"\u00d7", "\\ensuremath{\\times}"}, {"\u221a", "\\ensuremath{\\surd}"},
    {"\u2264", "\\ensuremath{\\le}"},    {"\u2265", "\\ensuremath{\\ge}"},
    {"\u2014", "\\textemdash{}"},        {"\u2013", "\\textendash{}"},
    {"\u2020", "\\textdagger{}"},        {"\u00b0", "\\ensuremath{^\\circ}"},
    {"\u00b5", "\\ensuremath{\\mu}"},    {"\u03bc", "\\ensuremath{\\mu}"},
};

}  // namespace

std::string escape_latex(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (static_cast<unsigned char>(c) >= 0x80) {
      bool replaced = false;
      for (const auto& symbol : kLatexSymbols) {
        if (text.substr(i, symbol.utf8.size()) == symbol.utf8) {
          out += symbol.latex;
          i += symbol.utf8.size() - 1;
          replaced = true;
          break;
        }
      }
      if (!replaced) out += c;  // other UTF-8 passes through to pdflatex's utf8 input
      continue;
    }
    switch (c) {
      case '\\':
        out += "\\textbackslash{}";
        break;
      case '{':
        out += "\\{";
        break;
      case '}':
        out += "\\}";
        break;
      case '$':
        out += "\\$";
        break;
      case '&':
        out += "\\&";
        break;
      case '#':
        out += "\\#";
        break;
      case '%':
        out += "\\%";
        break;
      case '_':
        out += "\\_";
        break;
      case '^':
        out += "\\textasciicircum{}";
        break;
      case '~':
        out += "\\textasciitilde{}";
        break;
      case '<':
        out += "\\textless{}";
        break;
      case '>':
        out += "\\textgreater{}";
        break;
      case '|':
        out += "\\textbar{}";
        break;
      case '\n':
        out += ' ';
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string escape_markdown(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '\\':
      case '`':
      case '*':
      case '_':
      case '[':
      case ']':
      case '<':
      case '>':
      case '|':
      case '#':
      case '&':  // else a name holding "&amp;" shows as "&" (an entity reference)
        out += '\\';
        out += c;
        break;
      case '\n':
        out += ' ';
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string csv_field(std::string_view text) { return logger::csv_field(text); }

std::string slug(std::string_view text) {
  std::string out;
  for (char c : text) {
    const bool keep = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    if (keep) {
      out += c;
    } else if (c >= 'A' && c <= 'Z') {
      out += static_cast<char>(c - 'A' + 'a');
    } else if (!out.empty() && out.back() != '-') {
      out += '-';
    }
  }
  while (!out.empty() && out.back() == '-') out.pop_back();
  return out.empty() ? "item" : out;
}

}  // namespace anemone::reports
