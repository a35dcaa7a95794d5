#include "anemone/reports/model_report.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "anemone/analysis/metrics.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::reports {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kVehicleColour = 6;  // black in the palette
constexpr int kModelColour = 1;    // vermillion

std::string horizon_title(const analysis::EvaluationReport& report) {
  if (std::isinf(report.horizon_s)) return "horizon inf (pure simulation)";
  return "horizon " + format_double(report.horizon_s) + " s";
}

void validate(const ModelReportInput& input) {
  for (std::size_t s = 0; s < input.segments.size(); ++s) {
    const auto& seg = input.segments[s];
    const auto n = static_cast<Eigen::Index>(seg.time_s.size());
    const std::string where = "segment " + format_int(static_cast<std::int64_t>(s));
    if (seg.inputs.rows() != n || seg.measured.rows() != n || seg.model.rows() != n) {
      throw Error(where + ": inputs, measured and model outputs need one row per time sample (" +
                  format_int(n) + ")");
    }
    if (seg.inputs.cols() != static_cast<Eigen::Index>(input.inputs.size())) {
      throw Error(where + ": " + format_int(seg.inputs.cols()) + " input columns, expected " +
                  format_int(static_cast<std::int64_t>(input.inputs.size())));
    }
    if (seg.measured.cols() != static_cast<Eigen::Index>(input.outputs.size()) ||
        seg.model.cols() != static_cast<Eigen::Index>(input.outputs.size())) {
      throw Error(where + ": output columns differ from the " +
                  format_int(static_cast<std::int64_t>(input.outputs.size())) + " outputs");
    }
  }
}

// One series over every segment, a NaN between segments so that no line crosses a gap.
template <typename Value>
Series trace(const ModelReportInput& input, const std::string& label, Value value, int colour,
             int dash) {
  Series series;
  series.label = label;
  series.colour = colour;
  series.dash = dash;
  for (std::size_t s = 0; s < input.segments.size(); ++s) {
    const auto& seg = input.segments[s];
    if (s > 0) {
      series.x.push_back(kNaN);
      series.y.push_back(kNaN);
    }
    for (std::size_t k = 0; k < seg.time_s.size(); ++k) {
      series.x.push_back(seg.time_s[k]);
      series.y.push_back(value(seg, static_cast<Eigen::Index>(k)));
    }
  }
  return series;
}

Axis time_axis() { return {"time", "s", false, {}, {}}; }

Figure inputs_figure(const ModelReportInput& input) {
  Figure figure;
  figure.id = "control-inputs";
  figure.caption = "Control inputs applied to the vehicle on " + input.mission + ".";
  for (std::size_t j = 0; j < input.inputs.size(); ++j) {
    XYPlot plot;
    plot.x = time_axis();
    plot.y = {input.inputs[j].name, input.inputs[j].unit, false, {}, {}};
    const auto c = static_cast<Eigen::Index>(j);
    plot.series.push_back(trace(
        input, "", [c](const SegmentTrace& seg, Eigen::Index k) { return seg.inputs(k, c); },
        static_cast<int>(j) % 6, 0));
    figure.panels.emplace_back(std::move(plot));
  }
  figure.panel_height_pt = 130.0;
  return figure;
}

Figure outputs_figure(const ModelReportInput& input) {
  Figure figure;
  figure.id = "outputs";
  figure.caption = "Vehicle (measured) and model outputs on " + input.mission +
                   ", the model in simulation mode (driven by the control inputs alone).";
  for (std::size_t i = 0; i < input.outputs.size(); ++i) {
    XYPlot plot;
    plot.x = time_axis();
    plot.y = {input.outputs[i].name, input.outputs[i].unit, false, {}, {}};
    const auto c = static_cast<Eigen::Index>(i);
    plot.series.push_back(trace(
        input, "vehicle",
        [c](const SegmentTrace& seg, Eigen::Index k) { return seg.measured(k, c); }, kVehicleColour,
        0));
    plot.series.push_back(trace(
        input, "model", [c](const SegmentTrace& seg, Eigen::Index k) { return seg.model(k, c); },
        kModelColour, 1));
    figure.panels.emplace_back(std::move(plot));
  }
  figure.panel_height_pt = 160.0;
  return figure;
}

Figure difference_figure(const ModelReportInput& input) {
  Figure figure;
  figure.id = "difference";
  figure.caption =
      "Difference model \u2212 vehicle of each output (angles wrapped to "
      "(\u2212180, 180] deg).";
  for (std::size_t i = 0; i < input.outputs.size(); ++i) {
    XYPlot plot;
    plot.x = time_axis();
    plot.y = {input.outputs[i].name + " error", input.outputs[i].unit, false, {}, {}};
    const auto c = static_cast<Eigen::Index>(i);
    const bool angle = input.outputs[i].is_angle;
    plot.series.push_back(trace(
        input, "",
        [c, angle](const SegmentTrace& seg, Eigen::Index k) {
          const double e = seg.model(k, c) - seg.measured(k, c);
          return angle ? analysis::wrap_degrees(e) : e;
        },
        kModelColour, 0));
    plot.references.push_back({"", 0.0});
    figure.panels.emplace_back(std::move(plot));
  }
  figure.panel_height_pt = 130.0;
  return figure;
}

Table metrics_table(const ModelReportInput& input, const analysis::EvaluationReport& report,
                    std::size_t index) {
  Table table;
  table.id = "metrics-" + format_int(static_cast<std::int64_t>(index + 1));
  table.caption = "Accuracy at " + horizon_title(report) +
                  " of the model beside its baselines, "
                  "under the same protocol (" +
                  format_int(report.samples) + " evaluated samples, warm-up " +
                  format_double(report.warmup_s) + " s).";
  table.columns.push_back({"Model", "", "", false});
  for (const auto& o : report.outputs) {
    table.columns.push_back({"RMSE", o.channel.unit, o.channel.name, true});
    table.columns.push_back({"NRMSE", "", o.channel.name, true});
    table.columns.push_back({"fit", "%", o.channel.name, true});
    table.columns.push_back({"max |e|", o.channel.unit, o.channel.name, true});
  }
  // Decimals per output from the RMSE and max |e| of every row.
  std::vector<int> digits;
  for (std::size_t i = 0; i < report.outputs.size(); ++i) {
    std::vector<double> values = {report.outputs[i].metrics.rmse,
                                  report.outputs[i].metrics.max_abs};
    for (const auto& b : report.baselines) {
      if (i < b.outputs.size()) {
        values.push_back(b.outputs[i].metrics.rmse);
        values.push_back(b.outputs[i].metrics.max_abs);
      }
    }
    digits.push_back(decimals_for(values, 3));
  }
  auto add_row = [&](const std::string& name, const std::vector<analysis::OutputReport>& outputs,
                     bool flagged) {
    std::vector<Cell> row;
    Cell label = Cell::label(name);
    label.flagged = flagged;
    row.push_back(label);
    for (std::size_t i = 0; i < report.outputs.size(); ++i) {
      const auto& m = i < outputs.size() ? outputs[i].metrics : analysis::ChannelMetrics{};
      row.push_back(Cell::number(m.rmse, digits[i]));
      row.push_back(Cell::number(m.nrmse, 3));
      row.push_back(Cell::number(m.fit_pct, 1));
      row.push_back(Cell::number(m.max_abs, digits[i]));
    }
    table.rows.push_back(std::move(row));
  };
  bool flagged = false;
  std::string flags;
  for (std::size_t i = 0; i < report.beaten_by.size() && i < report.outputs.size(); ++i) {
    if (report.beaten_by[i].empty()) continue;
    flagged = true;
    std::string names;
    for (const auto& b : report.beaten_by[i]) names += (names.empty() ? "" : ", ") + b;
    flags += (flags.empty() ? "" : "; ") + report.outputs[i].channel.name + " (by " + names + ")";
  }
  add_row(input.model.empty() ? "model" : input.model, report.outputs, flagged);
  for (const auto& b : report.baselines) {
    std::string name = b.name == "training_mean" ? "training mean"
                       : b.name == "arx"         ? "ARX"
                                                 : b.name;
    if (!b.anchored && !std::isinf(report.horizon_s)) name += " (not anchored)";
    add_row(name, b.outputs, false);
  }
  for (std::size_t k = 0; k < report.outputs.size(); ++k) {
    const std::size_t c = 1 + 4 * k;
    bold_best(table, c, Better::Lower);
    bold_best(table, c + 1, Better::Lower);
    bold_best(table, c + 2, Better::Higher);
    bold_best(table, c + 3, Better::Lower);
  }
  table.notes.push_back("Bold: the best value of each column.");
  if (flagged) {
    table.notes.push_back("\u2020 A naive baseline has a lower RMSE than the model on: " + flags +
                          ".");
  }
  if (!report.arx_orders.empty()) {
    std::string orders;
    for (std::size_t i = 0; i < report.arx_orders.size() && i < report.outputs.size(); ++i) {
      orders += (orders.empty() ? "" : "; ") + report.outputs[i].channel.name + ": " +
                report.arx_orders[i];
    }
    table.notes.push_back("ARX orders (AIC): " + orders + ".");
  }
  return table;
}

std::vector<double> lags_of(const analysis::Correlation& c) {
  return std::vector<double>(c.lags.begin(), c.lags.end());
}

std::vector<double> values_of(const analysis::Correlation& c) {
  return std::vector<double>(c.values.data(), c.values.data() + c.values.size());
}

Figure residual_figure(const ModelReportInput& input, const analysis::EvaluationReport& report) {
  Figure figure;
  figure.id = "residuals";
  figure.caption = "Residual tests at " + horizon_title(report) +
                   ": auto-correlation of the residual y \u2212 y_rep and its cross-correlation "
                   "with each input (positive lag: residual after input); dashed: the 99 % band "
                   "\u00b12.576/\u221aN of a white residual.";
  // One row per output: its auto-correlation, then its cross-correlation with each input.
  figure.columns = 1 + static_cast<int>(report.input_names.size());
  for (std::size_t i = 0; i < report.residuals.size() && i < report.outputs.size(); ++i) {
    const auto& test = report.residuals[i];
    const std::string& name = report.outputs[i].channel.name;
    XYPlot autoplot;
    autoplot.title = name + ": auto-correlation";
    autoplot.x = {"lag", "samples", false, {}, {}};
    autoplot.y = {"correlation", "", false, {}, {}};
    autoplot.series.push_back({"", lags_of(test.autocorrelation), values_of(test.autocorrelation),
                               SeriesStyle::LineMarkers, 0, 0});
    autoplot.references = {{"99 %", test.band}, {"", -test.band}};
    figure.panels.emplace_back(std::move(autoplot));
    for (std::size_t j = 0; j < test.cross.size(); ++j) {
      XYPlot cross;
      const std::string input_name = j < report.input_names.size() ? report.input_names[j]
                                     : j < input.inputs.size()     ? input.inputs[j].name
                                                                   : "input";
      cross.title = name + " \u00d7 ";
      cross.title += input_name;
      const double max_lag = test.cross[j].lags.empty() ? 1.0 : test.cross[j].lags.back();
      cross.x = {"lag", "samples", false, -max_lag, max_lag};
      cross.y = {"correlation", "", false, {}, {}};
      cross.series.push_back(
          {"", lags_of(test.cross[j]), values_of(test.cross[j]), SeriesStyle::Line, 2, 0});
      cross.references = {{"99 %", test.band}, {"", -test.band}};
      figure.panels.emplace_back(std::move(cross));
    }
  }
  figure.panel_height_pt = 140.0;
  return figure;
}

Table residual_table(const analysis::EvaluationReport& report) {
  Table table;
  table.id = "residual-tests";
  table.caption = "Lags outside the 99 % band at " + horizon_title(report) +
                  " (auto-correlation: lags 1..L; cross-correlation: lags \u2212L..L).";
  table.columns = {{"Output", "", "", false},
                   {"N", "", "", true},
                   {"Band", "", "", true},
                   {"Auto outside", "", "", true}};
  for (const auto& name : report.input_names)
    table.columns.push_back({"outside", "", "cross-correlation with " + name, true});
  for (std::size_t i = 0; i < report.residuals.size() && i < report.outputs.size(); ++i) {
    const auto& test = report.residuals[i];
    std::vector<Cell> row = {Cell::label(report.outputs[i].channel.name),
                             Cell::integer(test.samples), Cell::number(test.band, 4),
                             Cell::integer(test.autocorrelation.outside)};
    for (std::size_t j = 0; j < report.input_names.size(); ++j)
      row.push_back(j < test.cross.size() ? Cell::integer(test.cross[j].outside) : Cell::label(""));
    table.rows.push_back(std::move(row));
  }
  return table;
}

}  // namespace

Document build_model_report(const ModelReportInput& input) {
  validate(input);
  Document document;
  document.title =
      input.title.empty() ? "Model " + input.model + " on " + input.mission : input.title;

  Section summary{"Summary", {}};
  if (!input.evaluations.empty()) {
    const auto& first = input.evaluations.front();
    summary.blocks.emplace_back(
        Paragraph{"Model " + input.model + " evaluated on " + input.mission + ": " +
                  format_int(first.segments) + " test segments, " +
                  format_int(first.total_samples) + " samples at " + format_double(first.rate_hz) +
                  " Hz, of which " + format_int(first.samples) + " evaluated after a warm-up of " +
                  format_double(first.warmup_s) + " s per segment."});
  }
  for (const auto& note : input.notes) summary.blocks.emplace_back(Paragraph{note});
  document.sections.push_back(std::move(summary));

  Section metrics{"Accuracy", {}};
  for (std::size_t h = 0; h < input.evaluations.size(); ++h)
    metrics.blocks.emplace_back(metrics_table(input, input.evaluations[h], h));
  metrics.blocks.emplace_back(Paragraph{
      "Per output over the evaluated samples (e = y_rep - y, angles wrapped): RMSE = sqrt(1/N "
      "sum e^2); NRMSE = RMSE / std(y) (population std); fit = 100 (1 - ||e|| / ||y - mean(y)||) "
      "%; max |e|. At a finite horizon H every window of H seconds is anchored additively to the "
      "measured value at its start, for the model and every baseline (docs/evaluation.md)."});
  document.sections.push_back(std::move(metrics));

  if (!input.segments.empty()) {
    Section figures{"Model and vehicle", {}};
    if (!input.inputs.empty()) figures.blocks.emplace_back(inputs_figure(input));
    if (!input.outputs.empty()) {
      figures.blocks.emplace_back(outputs_figure(input));
      figures.blocks.emplace_back(difference_figure(input));
    }
    document.sections.push_back(std::move(figures));
  }

  for (const auto& report : input.evaluations) {
    if (report.residuals.empty()) continue;
    Section residuals{"Residual tests", {}};
    residuals.blocks.emplace_back(residual_table(report));
    residuals.blocks.emplace_back(residual_figure(input, report));
    document.sections.push_back(std::move(residuals));
    break;  // the first horizon that has them
  }

  document.sections.push_back(provenance_section(input.provenance));
  return document;
}

}  // namespace anemone::reports
