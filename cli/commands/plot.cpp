// plot: the quick look at one mission (reports/quick_look.hpp), to PNG, SVG or PDF.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <variant>

#include "anemone/logger/dataset.hpp"
#include "anemone/logger/export.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/reports/quick_look.hpp"
#include "anemone/reports/render.hpp"
#include "commands.hpp"

namespace anemone::cli {
namespace {

struct PlotArgs {
  std::string mission;
  std::string dataset;
  bool raw = false;
  std::vector<std::string> channels;
  std::string out;
};

void run_plot(const Context& ctx, const PlotArgs& a) {
  const std::string ext = std::filesystem::path(a.out).extension().string();
  if (ext != ".png" && ext != ".svg" && ext != ".pdf") {
    throw Error("--out " + a.out + ": give a .png, .svg or .pdf file");
  }
  auto db = ctx.open_existing_db();
  logger::MissionStore store(db);
  const auto mission = store.get_mission(a.mission);
  auto write = [&](const reports::Figure& figure) {
    // An empty panel drawn without a word looked like a plot of nothing happening.
    for (const auto& panel : figure.panels) {
      const auto* plot = std::get_if<reports::XYPlot>(&panel);
      if (!plot) continue;
      std::size_t points = 0;
      for (const auto& series : plot->series) {
        for (std::size_t i = 0; i < series.y.size(); ++i)
          points += std::isfinite(series.y[i]) && std::isfinite(series.x[i]) ? 1 : 0;
      }
      if (points < 2) {
        ctx.log("plot: warning: panel '" + plot->title + "' has " + std::to_string(points) +
                " finite sample(s): nothing to draw a line through");
      }
    }
    const std::string bytes = ext == ".png"   ? reports::render_png(figure)
                              : ext == ".svg" ? reports::render_svg(figure)
                                              : reports::render_pdf(figure);
    logger::write_output(a.out, [&](std::ostream& out) -> std::int64_t {
      out << bytes;
      return 0;
    });
  };
  if (a.raw) {
    const reports::Figure figure = reports::raw_figure(store, mission, a.channels);
    write(figure);
    ctx.log("plot: " + std::to_string(figure.panels.size()) + " raw channel(s) of mission " +
            a.mission + " in " + a.out);
    return;
  }
  logger::Dataset dataset;
  try {
    dataset = logger::load_dataset(store, mission, a.dataset);
  } catch (const Error& e) {
    throw Error(std::string(e.what()) + " (synchronize the mission first: anemone sync --mission " +
                a.mission + " --rate HZ)");
  }
  const reports::Figure figure = reports::dataset_figure(dataset, a.channels);
  write(figure);
  ctx.log("plot: " + std::to_string(figure.panels.size()) + " channel(s) of mission " + a.mission +
          " (dataset " + dataset.hash.substr(0, 12) + ") in " + a.out);
}

void register_plot(CLI::App& app, Context& ctx) {
  static PlotArgs args;
  auto* cmd = app.add_subcommand(
      "plot",
      "Quick look at one mission: its synchronized channels on a shared time axis, one panel per "
      "channel, gaps and segment cuts as breaks, to PNG, SVG or PDF (the latest dataset of the "
      "mission unless --dataset; the raw samples as stored with --raw)");
  cmd->add_option("--mission", args.mission, "Mission to plot")->required();
  auto* dataset = cmd->add_option("--dataset", args.dataset,
                                  "Stored dataset (hash or prefix); default: latest");
  cmd->add_flag("--raw", args.raw,
                "The raw samples of every stream as stored (no resampling, on the mission's "
                "timeline; recorded gaps and holes as breaks) instead of a synchronized dataset")
      ->excludes(dataset);
  cmd->add_option("--channels", args.channels,
                  "Channels, comma-separated (CHANNEL or STREAM.CHANNEL); default: all")
      ->delimiter(',')
      ->type_name("LIST");
  cmd->add_option("--out", args.out, "FILE.png, FILE.svg or FILE.pdf")->required();
  cmd->callback([&ctx] { run_plot(ctx, args); });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(85, register_plot);

}  // namespace anemone::cli
