#pragma once
// The real tools a report is read with: pdflatex for the LaTeX, a headless Chromium for the HTML,
// poppler's pdftoppm for the PDF. scripts/packages.txt installs them (CI runs these checks); a
// test skips with a message naming the missing tool and its package, never silently.
#include <QImage>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "image_checks.hpp"

namespace anemone::test {

inline bool have_tool(const std::string& name) {
  return std::system(("command -v " + name + " >/dev/null 2>&1").c_str()) == 0;
}

inline std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs `pdflatex` on `file` (a name inside `folder`, run from there, \input paths relative to it);
// true when it exits 0 and wrote the PDF. `log` receives the lines of the .log that report errors
// (LaTeX's "! ..." lines), or the whole tail when there is none.
inline bool pdflatex(const std::filesystem::path& folder, const std::string& file,
                     std::string& log) {
  const std::string stem = std::filesystem::path(file).stem().string();
  const std::string command =
      "cd '" + folder.string() +
      "' && timeout 120 pdflatex -interaction=nonstopmode -halt-on-error '" + file +
      "' >/dev/null 2>&1";
  const bool ok =
      std::system(command.c_str()) == 0 && std::filesystem::exists(folder / (stem + ".pdf"));
  const std::string text = slurp(folder / (stem + ".log"));
  log.clear();
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty() && line[0] == '!') log += line + "\n";
  }
  if (!ok && log.empty()) log = text.size() > 3000 ? text.substr(text.size() - 3000) : text;
  return ok;
}

// The packages a fragment's first line names ("% Needs \usepackage{booktabs,siunitx}.").
inline std::set<std::string> fragment_packages(const std::string& fragment) {
  const std::string first = fragment.substr(0, fragment.find('\n'));
  std::set<std::string> names;
  const std::regex needs(R"(\\usepackage\{([^}]*)\})");
  std::smatch m;
  if (!std::regex_search(first, m, needs)) return names;
  std::stringstream list(m[1].str());
  for (std::string name; std::getline(list, name, ',');) names.insert(name);
  return names;
}

// A minimal document around one fragment: only the six packages a fragment may need, no other
// preamble (no fontenc, no \sisetup, no colours or macros).
inline std::string minimal_document(const std::string& fragment_path) {
  return "\\documentclass{article}\n"
         "\\usepackage{booktabs,siunitx,graphicx,xcolor,etoolbox,multirow}\n"
         "\\begin{document}\n\\input{" +
         fragment_path + "}\n\\end{document}\n";
}

// Chromium's headless screenshot of `html` (a file) at `width` x `height` CSS pixels into `png`.
// As root Chromium refuses its sandbox, hence --no-sandbox; the profile is a throwaway folder.
inline bool chromium_screenshot(const std::filesystem::path& html, const std::filesystem::path& png,
                                int width, int height, const std::filesystem::path& profile) {
  const std::string command =
      "timeout 120 chromium --headless --no-sandbox --disable-gpu --hide-scrollbars "
      "--no-first-run --user-data-dir='" +
      profile.string() + "' --screenshot='" + png.string() +
      "' --window-size=" + std::to_string(width) + "," + std::to_string(height) + " 'file://" +
      html.string() + "' >/dev/null 2>&1";
  return std::system(command.c_str()) == 0 && std::filesystem::exists(png);
}

// Every page of `pdf` rasterized by pdftoppm at `dpi`, as images (empty when pdftoppm fails).
inline std::vector<QImage> pdf_pages(const std::filesystem::path& pdf,
                                     const std::filesystem::path& folder, int dpi = 40) {
  const std::filesystem::path stem = folder / "page";
  const std::string command = "pdftoppm -png -r " + std::to_string(dpi) + " '" + pdf.string() +
                              "' '" + stem.string() + "' 2>/dev/null";
  std::vector<QImage> pages;
  if (std::system(command.c_str()) != 0) return pages;
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(folder)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("page", 0) == 0 && e.path().extension() == ".png") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) pages.push_back(decode_png(slurp(f)));
  return pages;
}

// Inked pixels of a rasterized report page above its footer (the page number in the bottom
// margin, 56 of 842 pt): a page with anything on it but its number has some.
inline long long ink_above_footer(const QImage& page) {
  const int limit = static_cast<int>(page.height() * (1.0 - 56.0 / 842.0));
  long long ink = 0;
  for (int y = 0; y < limit; ++y) {
    for (int x = 0; x < page.width(); ++x) {
      const QColor c = page.pixelColor(x, y);
      if (c.red() < 200 || c.green() < 200 || c.blue() < 200) ++ink;
    }
  }
  return ink;
}

}  // namespace anemone::test
