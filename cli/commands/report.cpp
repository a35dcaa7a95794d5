// report: the report of one model (or a seed ensemble) on one mission, written in every format
// asked for. The work is reports::load_model_report (the calls `eval` makes) and
// reports::build_model_report; this file parses options and names the files.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <thread>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/reports/model_report.hpp"
#include "anemone/reports/sweep_report.hpp"
#include "anemone/reports/writers.hpp"
#include "anemone/schema/clock.hpp"
#include "anemone/schema/numbers.hpp"
#include "commands.hpp"

namespace anemone::cli {
namespace {

struct ReportArgs {
  std::string sweep_id;  // the comparative report of a sweep (no --model)
  std::vector<std::string> models;
  std::string mission;
  std::string out;
  std::vector<std::string> horizons = {"inf"};
  std::vector<std::string> formats;  // empty: all
  std::optional<double> warmup;
  std::string predictor = "anchor";
  double past = 0.0;
  bool horizons_given = false;  // --horizons on the command line (the default is "inf")
};

std::string join(const std::vector<std::string>& items, const std::string& separator) {
  std::string text;
  for (const auto& item : items) text += (text.empty() ? "" : separator) + item;
  return text;
}

std::string command_line(const ReportArgs& a) {
  std::string s = "anemone report";
  if (a.models.empty()) {
    s += (a.sweep_id.empty() ? "" : " " + a.sweep_id) + " --out " + a.out;
    if (!a.formats.empty()) s += " --format " + join(a.formats, ",");
    return s;
  }
  for (const auto& m : a.models) s += " --model " + m;
  s += " --mission " + a.mission + " --out " + a.out + " --horizons " + join(a.horizons, ",");
  if (!a.formats.empty()) s += " --format " + join(a.formats, ",");
  if (a.warmup) s += " --warmup " + format_double(*a.warmup);
  if (a.predictor != "anchor") s += " --predictor " + a.predictor;
  if (a.past > 0) s += " --past " + format_double(a.past);
  return s;
}

// The comparative report of a sweep, from the database alone.
void run_sweep_report(const Context& ctx, const ReportArgs& a,
                      const std::vector<reports::Format>& formats) {
  reports::SweepReportRequest request;
  request.sweep_id = a.sweep_id;
  request.provenance.database = ctx.db_path().string();
  request.provenance.program_version = std::string("anemone ") + ANEMONE_VERSION + " (" +
                                       std::string(analysis::kernel_build()) + " kernels)";
  request.provenance.date = utc_now_iso8601();
  request.provenance.command = command_line(a);
  request.provenance.cores = static_cast<int>(std::thread::hardware_concurrency());
  auto db = ctx.open_existing_db();
  const reports::LoadedSweepReport loaded = reports::load_sweep_report(db, request);
  reports::write_report(reports::build_sweep_report(loaded.input, loaded.options), a.out, formats);
  std::vector<std::string> names;
  names.reserve(formats.size());
  for (auto f : formats) names.push_back(reports::to_string(f));
  ctx.log("report: " + join(names, ", ") + " of sweep " + loaded.input.provenance.sweep_id + " (" +
          std::to_string(loaded.input.trials.size()) + " done trials) in " + a.out);
  if (loaded.trials_left > 0) {
    std::cerr << "anemone: warning: the sweep is not finished (" << loaded.trials_left
              << " trials pending or running): the report covers its done trials (sweep run "
                 "finishes it)\n";
  }
}

void run_report(const Context& ctx, const ReportArgs& a) {
  const std::vector<reports::Format> formats = reports::parse_formats(join(a.formats, ","));
  if (a.out.empty() || a.out == "-") {
    throw Error("--out names the report's folder (a report is several files; '" + a.out +
                "' is none)");
  }
  if (a.warmup && !(*a.warmup >= 0 && std::isfinite(*a.warmup)))
    throw Error("--warmup must be a number of seconds >= 0, got " + format_double(*a.warmup));
  if (a.models.empty()) {
    if (!a.mission.empty()) throw Error("--mission goes with --model (the report of one model)");
    if (a.horizons_given || a.warmup || a.predictor != "anchor" || a.past > 0) {
      // Ignored before, without a word: the sweep's own settings are what its report shows.
      throw Error(
          "--horizons, --warmup, --predictor and --past go with --model (the report of one "
          "model); a sweep's report shows what its trials were evaluated with (the spec's "
          "[eval])");
    }
    run_sweep_report(ctx, a, formats);
    return;
  }
  if (!a.sweep_id.empty()) throw Error("give a SWEEP_ID or --model, not both");
  if (a.mission.empty()) throw Error("the report of a model needs --mission NAME");
  reports::ModelReportRequest request;
  request.models = a.models;
  request.mission = a.mission;
  request.horizons_s.clear();
  for (const auto& h : a.horizons) {
    const double horizon = analysis::parse_horizon(h);
    if (std::find(request.horizons_s.begin(), request.horizons_s.end(), horizon) !=
        request.horizons_s.end())
      throw Error("--horizons: " + h + " is given twice");
    request.horizons_s.push_back(horizon);
  }
  request.warmup_s = a.warmup;
  request.predictor = analysis::parse_predictor(a.predictor);
  if (a.past > 0 && request.predictor == analysis::Predictor::Anchor)
    throw Error("--past goes with --predictor disturbance or input-disturbance");
  request.past_s = a.past;
  request.provenance.database = ctx.db_path().string();
  request.provenance.program_version = std::string("anemone ") + ANEMONE_VERSION;
  request.provenance.date = utc_now_iso8601();
  request.provenance.command = command_line(a);
  request.provenance.cores = static_cast<int>(std::thread::hardware_concurrency());

  auto db = ctx.open_existing_db();
  logger::MissionStore store(db);
  const reports::ModelReportInput input = reports::load_model_report(store, request);
  reports::write_report(reports::build_model_report(input), a.out, formats);
  std::vector<std::string> names;
  names.reserve(formats.size());
  for (auto f : formats) names.push_back(reports::to_string(f));
  ctx.log("report: " + join(names, ", ") + " of " + input.model + " on " + a.mission + " in " +
          a.out);
}

void register_report(CLI::App& app, Context& ctx) {
  auto args = std::make_shared<ReportArgs>();
  auto* cmd = app.add_subcommand(
      "report",
      "Write a report as HTML, PDF, Markdown, LaTeX and CSV (docs/reports.md): of a sweep "
      "(SWEEP_ID, the latest when left out: architectures ranked with mean +- std over folds "
      "and seeds, Wilcoxon tests against the best, heatmaps over P x Q, accuracy against "
      "parameters, learning curves, baselines), or with --model of a model (or a seed ensemble) "
      "on one --mission (metrics beside the baselines per horizon, inputs, vehicle and model "
      "outputs, their difference, residual tests). Nothing is trained.");
  cmd->add_option("SWEEP_ID", args->sweep_id, "Sweep id or unique prefix (default: the latest)");
  cmd->add_option("--model", args->models, "Model file (repeat for an ensemble)")
      ->type_name("FILE");
  cmd->add_option("--mission", args->mission, "Mission to evaluate the model on");
  cmd->add_option("--out", args->out, "Output folder (created)")->required()->type_name("DIR");
  cmd->add_option("--horizons", args->horizons,
                  "Horizons in seconds, comma-separated; inf = pure simulation")
      ->delimiter(',')
      ->type_name("LIST");
  cmd->add_option("--format", args->formats,
                  "Formats, comma-separated: html, pdf, md, tex, csv (default: all)")
      ->delimiter(',')
      ->type_name("LIST");
  cmd->add_option("--warmup", args->warmup,
                  "Warm-up excluded from metrics per segment, seconds (default: 5 grid samples)")
      ->type_name("SECONDS");
  cmd->add_option("--predictor", args->predictor,
                  "--model: how each window is predicted, as eval --predictor (anchor, or "
                  "disturbance: the model's error rate over the past held; input-disturbance: "
                  "a constant on each input fitted to the past; docs/evaluation.md)")
      ->check(CLI::IsMember({"anchor", "disturbance", "input-disturbance"}));
  cmd->add_option("--past", args->past,
                  "--predictor disturbance or input-disturbance: seconds of measured past "
                  "(default 0: the horizon)")
      ->type_name("SECONDS");
  cmd->callback([args, cmd, &ctx] {
    args->horizons_given = cmd->count("--horizons") > 0;
    run_report(ctx, *args);
  });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(80, register_report);

}  // namespace anemone::cli
