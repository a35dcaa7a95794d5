// report and plot in a build without Qt (ANEMONE_WITH_QT=OFF, cli/CMakeLists.txt): reports/
// draws with Qt, so these commands keep their names and their place in `anemone --help`, take
// any arguments, and refuse to run as a usage error (exit 2) that says how to get them.
#include <string>

#include "commands.hpp"

namespace anemone::cli {
namespace {

void add_without_qt(CLI::App& app, const std::string& name, const std::string& description) {
  auto* cmd = app.add_subcommand(name, description + " Not in this build (built without Qt).");
  // Every argument after the name is left to this command, which reads none of them (without
  // the fallthrough the app sets, they would reach the app, which would refuse them first).
  cmd->fallthrough(false);
  cmd->allow_extras();
  cmd->callback([name] {
    throw CLI::ValidationError(
        name, "not in this build (built without Qt; rebuild with -DANEMONE_WITH_QT=ON)");
  });
}

void register_report(CLI::App& app, Context& /*ctx*/) {
  add_without_qt(app, "report",
                 "Write a report as HTML, PDF, Markdown, LaTeX and CSV, of a sweep or of a model "
                 "on one mission (docs/reports.md).");
}

void register_plot(CLI::App& app, Context& /*ctx*/) {
  add_without_qt(app, "plot",
                 "Quick look at one mission: its channels on a shared time axis, to PNG, SVG or "
                 "PDF.");
}

}  // namespace

// The orders of report.cpp and plot.cpp.
ANEMONE_REGISTER_COMMANDS(80, register_report);
ANEMONE_REGISTER_COMMANDS(85, register_plot);

}  // namespace anemone::cli
