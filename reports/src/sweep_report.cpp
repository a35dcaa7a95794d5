#include "anemone/reports/sweep_report.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <tuple>

#include "anemone/reports/statistics.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/sweeps/rank.hpp"

namespace anemone::reports {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const std::set<std::string> kNaiveBaselines = {"hold", "training_mean"};

// The direction of a rank metric is the sweeps' (sweeps/rank.hpp), which ranks the table.
bool higher_is_better(const std::string& metric) {
  return sweeps::metric_direction(metric) == sweeps::Direction::HigherIsBetter;
}

double metric_of(const OutputScore& score, const std::string& metric) {
  if (metric == "fit_pct") return score.fit_pct;
  if (metric == "rmse") return score.rmse;
  if (metric == "nrmse") return score.nrmse;
  if (metric == "max_abs") return score.max_abs;
  throw Error("unknown rank metric '" + metric + "' (expected fit_pct, rmse, nrmse or max_abs)");
}

std::string metric_name(const std::string& metric) {
  if (metric == "fit_pct") return "fit";
  if (metric == "rmse") return "RMSE";
  if (metric == "nrmse") return "NRMSE";
  return "max |e|";
}

std::string metric_unit(const std::string& metric) { return metric == "fit_pct" ? "%" : ""; }

std::string horizon_title(const std::string& horizon) {
  return horizon == "inf" ? "horizon inf (pure simulation)" : "horizon " + horizon + " s";
}

std::string baseline_title(const std::string& name) {
  if (name == "training_mean") return "training mean";
  if (name == "arx") return "ARX";
  return name;
}

const OutputScore& score_at(const HorizonScores& metrics, const std::string& horizon,
                            const std::string& output, const std::string& who) {
  const auto h = metrics.find(horizon);
  if (h == metrics.end()) throw Error(who + " has no metrics for horizon " + horizon);
  const auto o = h->second.find(output);
  if (o == h->second.end())
    throw Error(who + " has no metrics for output " + output + " at horizon " + horizon);
  return o->second;
}

std::string trial_name(const TrialResult& trial) {
  return "trial (" + trial.configuration + ", fold " + format_int(trial.fold) + ", seed " +
         format_int(trial.seed) + ")";
}

std::string rank_horizon_of(const SweepReportInput& input, const SweepReportOptions& options) {
  if (input.horizons.empty()) throw Error("a sweep report needs at least one horizon");
  if (options.rank_horizon.empty()) return input.horizons.front();
  if (std::find(input.horizons.begin(), input.horizons.end(), options.rank_horizon) ==
      input.horizons.end())
    throw Error("the rank horizon " + options.rank_horizon + " is not one of the sweep's horizons");
  return options.rank_horizon;
}

// The ranking score of one set of metrics: the rank metric at the rank horizon, averaged over
// outputs in the order of their names, as sweeps::rank_value averages a stored trial's (so that
// `sweep results` and the report rank the same doubles).
double rank_score(const HorizonScores& metrics, const SweepReportInput& input,
                  const std::string& horizon, const std::string& metric, const std::string& who) {
  std::map<std::string, double> by_name;
  for (const auto& output : input.outputs)
    by_name[output.name] = metric_of(score_at(metrics, horizon, output.name, who), metric);
  std::vector<double> values;
  values.reserve(by_name.size());
  for (const auto& [name, value] : by_name) values.push_back(value);
  return sweeps::mean_score(values);
}

std::vector<const TrialResult*> trials_of(const SweepReportInput& input,
                                          const std::string& configuration) {
  std::vector<const TrialResult*> trials;
  for (const auto& trial : input.trials) {
    if (trial.configuration == configuration) trials.push_back(&trial);
  }
  return trials;
}

std::vector<std::string> baseline_names(const SweepReportInput& input) {
  std::vector<std::string> names;
  for (const auto& b : input.baselines) {
    if (std::find(names.begin(), names.end(), b.name) == names.end()) names.push_back(b.name);
  }
  return names;
}

// Mean ± std over the baseline's folds of one metric.
MeanStd baseline_stat(const SweepReportInput& input, const std::string& name,
                      const std::string& horizon, const std::string& output,
                      const std::string& metric) {
  std::vector<double> values;
  for (const auto& b : input.baselines) {
    if (b.name != name) continue;
    values.push_back(metric_of(score_at(b.metrics, horizon, output,
                                        "baseline " + name + " (fold " + format_int(b.fold) + ")"),
                               metric));
  }
  return mean_std(values);
}

MeanStd trial_stat(const std::vector<const TrialResult*>& trials, const std::string& horizon,
                   const std::string& output, const std::string& metric) {
  std::vector<double> values;
  values.reserve(trials.size());
  for (const auto* t : trials)
    values.push_back(metric_of(score_at(t->metrics, horizon, output, trial_name(*t)), metric));
  return mean_std(values);
}

// Mean ± std of two or more values; one value alone has no spread to show.
Cell stat_cell(const MeanStd& stat, int digits) {
  return stat.n >= 2 ? Cell::mean_std(stat.mean, stat.std, digits)
                     : Cell::number(stat.mean, digits);
}

double parse_or_nan(const std::string& text) { return parse_double(text).value_or(kNaN); }

// Sorted distinct option values, numerically when they all parse as numbers.
std::vector<std::string> sorted_values(const std::set<std::string>& values) {
  std::vector<std::string> sorted(values.begin(), values.end());
  const bool numeric = std::all_of(sorted.begin(), sorted.end(), [](const std::string& v) {
    return parse_double(v).has_value();
  });
  if (numeric) {
    std::sort(sorted.begin(), sorted.end(), [](const std::string& a, const std::string& b) {
      return parse_or_nan(a) < parse_or_nan(b);
    });
  }
  return sorted;
}

Table architecture_table(const SweepReportInput& input,
                         const std::vector<ConfigurationSummary>& summaries,
                         const std::string& rank_horizon, const std::string& rank_metric) {
  Table table;
  table.id = "architectures";
  table.caption = "Architectures ranked by mean " + metric_name(rank_metric) + " at " +
                  horizon_title(rank_horizon) +
                  " averaged over outputs; mean \u00b1 std over "
                  "folds and seeds; baselines below the line, mean \u00b1 std over folds.";
  table.columns.push_back({"Configuration", "", "", false});
  table.columns.push_back({"Parameters", "", "", true});
  for (const auto& h : input.horizons) {
    for (const auto& o : input.outputs) {
      table.columns.push_back({"fit " + o.name, "%", horizon_title(h), true});
      table.columns.push_back({"RMSE " + o.name, o.unit, horizon_title(h), true});
    }
  }
  // The rank score per seed (the ranking) and, beside it, the seed ensemble's.
  const std::string score_group = metric_name(rank_metric) + ", " + horizon_title(rank_horizon);
  const bool ensembles = !input.ensembles.empty();
  table.columns.push_back({"Per seed", metric_unit(rank_metric), score_group, true});
  if (ensembles) table.columns.push_back({"Ensemble", metric_unit(rank_metric), score_group, true});
  table.columns.push_back({"Training", "s", "", true});
  table.columns.push_back({"Rank", "", "", true});

  const auto baselines = baseline_names(input);
  // Decimals per column from the configurations' values.
  const std::size_t metric_columns = input.horizons.size() * input.outputs.size() * 2;
  std::vector<std::vector<double>> column_values(metric_columns);
  std::vector<double> times;
  for (const auto& s : summaries) {
    const auto trials = trials_of(input, s.configuration);
    std::size_t k = 0;
    for (const auto& h : input.horizons) {
      for (const auto& o : input.outputs) {
        column_values[k++].push_back(trial_stat(trials, h, o.name, "fit_pct").mean);
        column_values[k++].push_back(trial_stat(trials, h, o.name, "rmse").mean);
      }
    }
    times.push_back(s.mean_training_s);
  }
  // (The baselines print with the configurations' decimals: a far-off training mean must not
  // round every configuration's RMSE to whole units.)
  // The rank score of each trial and baseline fold, for the score columns.
  auto trial_scores = [&](const std::vector<const TrialResult*>& trials) {
    std::vector<double> values;
    values.reserve(trials.size());
    for (const auto* t : trials)
      values.push_back(rank_score(t->metrics, input, rank_horizon, rank_metric, trial_name(*t)));
    return mean_std(values);
  };
  auto baseline_scores = [&](const std::string& name) {
    std::vector<double> values;
    for (const auto& b : input.baselines) {
      if (b.name == name) {
        values.push_back(rank_score(b.metrics, input, rank_horizon, rank_metric,
                                    "baseline " + name + " (fold " + format_int(b.fold) + ")"));
      }
    }
    return mean_std(values);
  };
  std::vector<double> score_values;
  for (const auto& s : summaries) {
    score_values.push_back(s.score);
    score_values.push_back(s.ensemble_score);
  }
  // Decimals from the configurations alone: a far-off baseline (training mean at NRMSE 1.1)
  // must not round 0.509 and 0.515 to the same 0.51.
  const int score_digits = decimals_for(score_values, 3);

  std::vector<int> digits(metric_columns);
  for (std::size_t k = 0; k < metric_columns; ++k)
    digits[k] = k % 2 == 0 ? 1 : decimals_for(column_values[k], 3);
  const int time_digits = decimals_for(times, 3);

  for (const auto& s : summaries) {
    const auto trials = trials_of(input, s.configuration);
    std::vector<Cell> row;
    Cell name = Cell::label(s.configuration);
    name.flagged = s.beaten_by_naive;
    row.push_back(name);
    row.push_back(Cell::integer(s.parameters));
    std::size_t k = 0;
    for (const auto& h : input.horizons) {
      for (const auto& o : input.outputs) {
        const MeanStd fit = trial_stat(trials, h, o.name, "fit_pct");
        const MeanStd rmse = trial_stat(trials, h, o.name, "rmse");
        row.push_back(stat_cell(fit, digits[k++]));
        row.push_back(stat_cell(rmse, digits[k++]));
      }
    }
    const MeanStd score = trial_scores(trials);
    row.push_back(stat_cell(score, score_digits));
    if (ensembles) {
      row.push_back(
          s.ensemble_folds > 0
              ? stat_cell({s.ensemble_score, s.ensemble_std, s.ensemble_folds}, score_digits)
              : Cell::label("\u2014"));
    }
    row.push_back(Cell::number(s.mean_training_s, time_digits));
    row.push_back(s.rank > 0 ? Cell::integer(s.rank) : Cell::label("\u2014"));
    table.rows.push_back(std::move(row));
  }
  for (const auto& name : baselines) {
    std::vector<Cell> row;
    row.push_back(Cell::label(baseline_title(name)));
    row.push_back(Cell::label(""));
    std::size_t k = 0;
    for (const auto& h : input.horizons) {
      for (const auto& o : input.outputs) {
        const MeanStd fit = baseline_stat(input, name, h, o.name, "fit_pct");
        const MeanStd rmse = baseline_stat(input, name, h, o.name, "rmse");
        row.push_back(stat_cell(fit, digits[k++]));
        row.push_back(stat_cell(rmse, digits[k++]));
      }
    }
    const MeanStd score = baseline_scores(name);
    row.push_back(stat_cell(score, score_digits));
    if (ensembles) row.push_back(Cell::label(""));
    row.push_back(Cell::label(""));
    row.push_back(Cell::label(""));
    table.rows.push_back(std::move(row));
  }
  // The best of every accuracy column over configurations and baselines alike (a baseline that
  // wins is shown winning); training time over configurations.
  for (std::size_t k = 0; k < metric_columns; ++k)
    bold_best(table, 2 + k, k % 2 == 0 ? Better::Higher : Better::Lower);
  const Better score_better = higher_is_better(rank_metric) ? Better::Higher : Better::Lower;
  const std::size_t score_column = 2 + metric_columns;
  bold_best(table, score_column, score_better);
  const std::size_t time_column = score_column + (ensembles ? 2 : 1);
  if (!summaries.empty()) {
    std::vector<std::size_t> configuration_rows(summaries.size());
    for (std::size_t r = 0; r < summaries.size(); ++r) configuration_rows[r] = r;
    if (ensembles) bold_best(table, score_column + 1, score_better, configuration_rows);
    bold_best(table, time_column, Better::Lower, configuration_rows);
  }
  table.notes.push_back(
      "Bold: the best value of each column. \u2020: a naive baseline (hold or "
      "training mean) has a lower mean RMSE on at least one output and horizon.");
  table.notes.push_back(
      "Per seed: the rank score (" + score_group +
      ", averaged over outputs) of each trial, mean \u00b1 std over folds and seeds; the "
      "ranking follows it." +
      (ensembles ? std::string(" Ensemble: per fold, the mean output of the configuration's "
                               "seeds' stored models, simulated on the fold's held-out data and "
                               "scored the same way; mean \u00b1 std over folds.")
                 : std::string()));
  return table;
}

struct Comparison {
  Table table;
  std::set<WilcoxonMethod> methods;
};

Comparison wilcoxon_table(const SweepReportInput& input,
                          const std::vector<ConfigurationSummary>& summaries,
                          const std::string& horizon, const std::string& metric) {
  Comparison result;
  Table& table = result.table;
  table.id = "wilcoxon";
  const std::string best = summaries.front().configuration;
  table.caption = "Wilcoxon signed-rank test of the best configuration (" + best +
                  ") against each other one, paired over (fold, seed): differences d = best "
                  "\u2212 other of the " +
                  metric_name(metric) + " at " + horizon_title(horizon) + " averaged over outputs.";
  table.columns = {{"Configuration", "", "", false},
                   {"Pairs", "", "", true},
                   {"Zero d", "", "", true},
                   {"Mean d", metric_unit(metric), "", true},
                   {"W+", "", "", true},
                   {"W\u2212", "", "", true},
                   {"p", "", "", true},
                   {"p (Holm)", "", "", true},
                   {"Test", "", "", false}};
  using Key = std::tuple<int, std::int64_t>;
  auto scores_by_pair = [&](const std::string& configuration) {
    std::map<Key, double> scores;
    for (const auto* t : trials_of(input, configuration))
      scores[{t->fold, t->seed}] = rank_score(t->metrics, input, horizon, metric, trial_name(*t));
    return scores;
  };
  const auto best_scores = scores_by_pair(best);
  std::vector<WilcoxonResult> tests;
  std::vector<double> mean_differences;
  for (std::size_t i = 1; i < summaries.size(); ++i) {
    const auto other = scores_by_pair(summaries[i].configuration);
    std::vector<double> a;
    std::vector<double> b;
    for (const auto& [key, value] : best_scores) {
      const auto it = other.find(key);
      if (it == other.end() || !std::isfinite(value) || !std::isfinite(it->second)) continue;
      a.push_back(value);
      b.push_back(it->second);
    }
    tests.push_back(wilcoxon_signed_rank(a, b));
    double sum = 0.0;
    for (std::size_t k = 0; k < a.size(); ++k) sum += a[k] - b[k];
    mean_differences.push_back(a.empty() ? kNaN : sum / static_cast<double>(a.size()));
  }
  std::vector<double> p;
  p.reserve(tests.size());
  for (const auto& t : tests) p.push_back(t.p_value);
  const std::vector<double> holm = holm_adjust(p);
  const int d_digits = decimals_for(mean_differences, 3);
  auto p_cell = [](double value) {
    return value < 1e-4 ? Cell::label("< 0.0001") : Cell::number(value, 4);
  };
  for (std::size_t i = 0; i < tests.size(); ++i) {
    const auto& t = tests[i];
    result.methods.insert(t.method);
    table.rows.push_back({Cell::label(summaries[i + 1].configuration), Cell::integer(t.pairs),
                          Cell::integer(t.zeros), Cell::number(mean_differences[i], d_digits),
                          Cell::number(t.w_plus, 1), Cell::number(t.w_minus, 1), p_cell(t.p_value),
                          p_cell(holm[i]),
                          Cell::label(to_string(t.method) + (t.ties ? ", ties" : ""))});
  }
  table.notes.push_back(
      "Zero differences are dropped (Wilcoxon's method); tied |d| get the mean of their ranks. "
      "Exact: the permutation distribution of W+ over all 2^n sign assignments of the ranks "
      "(n \u2264 " +
      format_int(kWilcoxonExactMaxPairs) +
      "). Normal approximation: tie-corrected "
      "variance, continuity correction 1/2. p two-sided; Holm adjustment over the " +
      format_int(static_cast<std::int64_t>(tests.size())) + " comparisons.");
  return result;
}

// Per-mission sweeps: each mission's best configuration scored on every mission.
Table transfer_table(const SweepReportInput& input, const std::string& horizon,
                     const std::string& metric) {
  Table table;
  table.id = "transfer";
  table.caption = "Transfer between missions: the best configuration of each mission (by mean " +
                  metric_name(metric) + " at " + horizon_title(horizon) +
                  " over that mission's folds and seeds) scored on every mission, averaged over "
                  "outputs.";
  table.columns = {{"Trained on", "", "", false}, {"Configuration", "", "", false}};
  for (const auto& m : input.transfer_missions)
    table.columns.push_back({m, metric_unit(metric), "scored on", true});
  std::vector<double> values;
  for (const auto& row : input.transfer) {
    for (const auto& [mission, v] : row.scores) values.push_back(v);
  }
  const int digits = decimals_for(values, 3);
  for (const auto& row : input.transfer) {
    std::vector<Cell> cells = {Cell::label(row.trained_on), Cell::label(row.configuration)};
    for (const auto& m : input.transfer_missions) {
      const auto it = row.scores.find(m);
      cells.push_back(it == row.scores.end() ? Cell::label("\u2014")
                                             : Cell::number(it->second, digits));
    }
    table.rows.push_back(std::move(cells));
  }
  for (std::size_t c = 2; c < table.columns.size(); ++c)
    bold_best(table, c, higher_is_better(metric) ? Better::Higher : Better::Lower);
  table.notes.push_back(
      "On its own mission (the diagonal): the cross-validated mean over that mission's folds "
      "and seeds. On another mission: the mean over its fold models (each trained on k \u2212 1 "
      "blocks of its own mission) simulated on the whole other mission. Bold: the best of each "
      "column. Nothing is retrained.");
  return table;
}

Figure heatmap_figure(const std::vector<ConfigurationSummary>& summaries,
                      const SweepReportOptions& options, const std::string& horizon,
                      const std::string& metric, int& left_out) {
  std::set<std::string> hidden_values;
  std::set<std::string> p_values;
  std::set<std::string> q_values;
  left_out = 0;
  for (const auto& s : summaries) {
    const auto p = s.options.find(options.p_option);
    const auto q = s.options.find(options.q_option);
    const auto h = s.options.find(options.hidden_option);
    if (p == s.options.end() || q == s.options.end() || h == s.options.end()) {
      ++left_out;
      continue;
    }
    p_values.insert(p->second);
    q_values.insert(q->second);
    hidden_values.insert(h->second);
  }
  Figure figure;
  figure.id = "heatmaps";
  figure.caption = "Mean " + metric_name(metric) + " (" + horizon_title(horizon) +
                   ", averaged over outputs) over the IIR orders P and Q, one panel per hidden "
                   "size, all on one colour scale; darker is lower (" +
                   (higher_is_better(metric) ? "worse" : "better") + "), white cells were not run.";
  const auto ps = sorted_values(p_values);
  const auto qs = sorted_values(q_values);
  const auto hs = sorted_values(hidden_values);
  for (const auto& hidden : hs) {
    Heatmap map;
    map.title = "hidden = " + hidden;
    map.x = {"Q (feed-forward order)", "", false, {}, {}};
    map.y = {"P (feedback order)", "", false, {}, {}};
    map.x_labels = qs;
    map.y_labels = ps;
    map.values.assign(ps.size(), std::vector<double>(qs.size(), kNaN));
    map.digits = metric == "fit_pct" ? 1 : 3;
    for (const auto& s : summaries) {
      const auto h = s.options.find(options.hidden_option);
      if (h == s.options.end() || h->second != hidden) continue;
      const auto p = s.options.find(options.p_option);
      const auto q = s.options.find(options.q_option);
      if (p == s.options.end() || q == s.options.end()) continue;
      const auto r =
          static_cast<std::size_t>(std::find(ps.begin(), ps.end(), p->second) - ps.begin());
      const auto c =
          static_cast<std::size_t>(std::find(qs.begin(), qs.end(), q->second) - qs.begin());
      map.values[r][c] = s.score;
    }
    figure.panels.emplace_back(std::move(map));
  }
  // One colour scale for every panel, so that colours compare across hidden sizes.
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (const auto& panel : figure.panels) {
    for (const auto& row : std::get<Heatmap>(panel).values) {
      for (double v : row) {
        if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
      }
    }
  }
  if (lo <= hi) {
    for (auto& panel : figure.panels) {
      std::get<Heatmap>(panel).scale_min = lo;
      std::get<Heatmap>(panel).scale_max = hi;
    }
  }
  figure.columns = figure.panels.size() > 1 ? 2 : 1;
  figure.panel_height_pt = figure.columns == 2 ? 190.0 : 220.0;
  if (figure.columns == 1) figure.width_pt = 320.0;
  return figure;
}

Figure pareto_figure(const SweepReportInput& input,
                     const std::vector<ConfigurationSummary>& summaries, const std::string& horizon,
                     const std::string& metric, std::vector<std::size_t>& front) {
  std::vector<double> sizes;
  std::vector<double> accuracy;
  std::vector<double> scores;
  for (const auto& s : summaries) {
    sizes.push_back(static_cast<double>(s.parameters));
    scores.push_back(s.score);
    accuracy.push_back(higher_is_better(metric) ? s.score : -s.score);
  }
  front = pareto_front(sizes, accuracy);
  XYPlot plot;
  const double smallest = *std::min_element(sizes.begin(), sizes.end());
  const double largest = *std::max_element(sizes.begin(), sizes.end());
  plot.x = {"trainable parameters", "", smallest > 0.0 && largest / smallest > 20.0, {}, {}};
  plot.y = {metric_name(metric) + " (mean over outputs)", metric_unit(metric), false, {}, {}};
  plot.series.push_back({"configurations", sizes, scores, SeriesStyle::Markers, 5, 0});
  Series line{"Pareto front", {}, {}, SeriesStyle::LineMarkers, 1, 0};
  for (std::size_t i : front) {
    line.x.push_back(sizes[i]);
    line.y.push_back(scores[i]);
  }
  plot.series.push_back(std::move(line));
  // A baseline far off the configurations' range would squash them into a strip: it is named
  // in the caption instead of drawn (farther than twice the range from it, at least 0.5 % of
  // the value).
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (double v : scores) {
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  }
  const double margin = std::max(2.0 * (hi - lo), 0.005 * std::max(std::abs(lo), std::abs(hi)));
  std::string off_scale;
  for (const auto& name : baseline_names(input)) {
    if (kNaiveBaselines.count(name) == 0 && name != "arx") continue;
    double sum = 0.0;
    for (const auto& o : input.outputs)
      sum += baseline_stat(input, name, horizon, o.name, metric).mean;
    const double value = sum / static_cast<double>(std::max<std::size_t>(1, input.outputs.size()));
    if (!std::isfinite(value)) continue;
    if (lo <= hi && (value < lo - margin || value > hi + margin)) {
      off_scale += (off_scale.empty() ? "" : ", ") + baseline_title(name) + " " +
                   format_fixed(value, decimals_for(scores, 3));
    } else {
      plot.references.push_back({baseline_title(name), value});
    }
  }
  Figure figure;
  figure.id = "pareto";
  figure.caption =
      "Mean " + metric_name(metric) + " at " + horizon_title(horizon) +
      " against the parameter count of each configuration; the line joins the "
      "Pareto front (no other configuration is both smaller and more accurate); "
      "dashed lines: the baselines' scores" +
      (off_scale.empty() ? std::string(".") : "; off the scale and not drawn: " + off_scale + ".");
  figure.panels.emplace_back(std::move(plot));
  figure.panel_height_pt = 230.0;
  return figure;
}

// Mean learning curves of the best configurations, epoch by epoch over the trials' common length.
Figure learning_figure(const SweepReportInput& input,
                       const std::vector<ConfigurationSummary>& summaries, int count, bool& any) {
  XYPlot plot;
  plot.x = {"epoch", "", false, {}, {}};
  plot.y = {"loss", "", false, {}, {}};
  any = false;
  bool positive = true;
  double lo = std::numeric_limits<double>::infinity();
  double hi = 0.0;
  const int shown = std::min<int>(count, static_cast<int>(summaries.size()));
  for (int i = 0; i < shown; ++i) {
    const auto trials = trials_of(input, summaries[i].configuration);
    for (int which = 0; which < 2; ++which) {
      std::size_t length = std::numeric_limits<std::size_t>::max();
      std::vector<const LearningCurve*> curves;
      for (const auto* t : trials) {
        const auto& values = which == 0 ? t->curve.training_loss : t->curve.validation_loss;
        if (values.empty()) continue;
        curves.push_back(&t->curve);
        length = std::min({length, values.size(), t->curve.epoch.size()});
      }
      if (curves.empty() || length == 0) continue;
      Series series;
      series.label = summaries[i].configuration + (which == 0 ? " training" : " validation");
      series.colour = i;
      series.dash = which;
      for (std::size_t k = 0; k < length; ++k) {
        double sum = 0.0;
        for (const auto* c : curves) sum += (which == 0 ? c->training_loss : c->validation_loss)[k];
        const double mean = sum / static_cast<double>(curves.size());
        series.x.push_back(curves.front()->epoch[k]);
        series.y.push_back(mean);
        if (std::isfinite(mean)) {
          positive = positive && mean > 0.0;
          lo = std::min(lo, mean);
          hi = std::max(hi, mean);
        }
      }
      plot.series.push_back(std::move(series));
      any = true;
    }
  }
  plot.y.log = positive && lo > 0.0 && hi / lo > 10.0;
  Figure figure;
  figure.id = "learning-curves";
  figure.caption = "Learning curves of the " + format_int(shown) +
                   " best configurations: the loss per epoch averaged over folds and seeds "
                   "(solid: training, dashed: validation).";
  figure.panels.emplace_back(std::move(plot));
  figure.panel_height_pt = 230.0;
  return figure;
}

}  // namespace

std::vector<ConfigurationSummary> summarize_configurations(const SweepReportInput& input,
                                                           const SweepReportOptions& options) {
  const std::string horizon = rank_horizon_of(input, options);
  const std::string& metric = options.rank_metric;
  metric_of(OutputScore{}, metric);  // validates the name
  std::vector<ConfigurationSummary> summaries;
  std::vector<std::vector<double>> scores;  // per summary, each trial's rank score
  for (const auto& trial : input.trials) {
    auto it = std::find_if(summaries.begin(), summaries.end(),
                           [&](const auto& s) { return s.configuration == trial.configuration; });
    if (it == summaries.end()) {
      summaries.push_back(
          {trial.configuration, trial.options, trial.parameters, 0, 0.0, 0.0, 0, false});
      scores.emplace_back();
      it = summaries.end() - 1;
    }
    ++it->trials;
    it->mean_training_s += trial.training_s;
    scores[static_cast<std::size_t>(it - summaries.begin())].push_back(
        rank_score(trial.metrics, input, horizon, metric, trial_name(trial)));
  }
  for (auto& s : summaries) s.mean_training_s /= static_cast<double>(s.trials);
  for (auto& s : summaries) {
    std::vector<double> values;
    for (const auto& e : input.ensembles) {
      if (e.configuration != s.configuration) continue;
      values.push_back(rank_score(
          e.metrics, input, horizon, metric,
          "the seed ensemble of " + e.configuration + " (fold " + format_int(e.fold) + ")"));
      s.ensemble_members = std::max(s.ensemble_members, e.members);
    }
    if (values.empty()) continue;
    const MeanStd e = mean_std(values);
    s.ensemble_score = e.mean;
    s.ensemble_std = e.std;
    s.ensemble_folds = static_cast<int>(values.size());
  }
  // Flag against the naive baselines' mean RMSE, output by output, horizon by horizon.
  for (auto& s : summaries) {
    const auto trials = trials_of(input, s.configuration);
    for (const auto& h : input.horizons) {
      for (const auto& o : input.outputs) {
        const double own = trial_stat(trials, h, o.name, "rmse").mean;
        for (const auto& name : baseline_names(input)) {
          if (kNaiveBaselines.count(name) == 0) continue;
          const double naive = baseline_stat(input, name, h, o.name, "rmse").mean;
          if (std::isfinite(naive) && (!std::isfinite(own) || naive < own))
            s.beaten_by_naive = true;
        }
      }
    }
  }
  // The one ranking (sweeps/rank.hpp): the mean over trials, competition ranking on ties
  // ("1, 2, 2, 4"), the unranked (no number) last with rank 0; `sweep results` prints the same.
  std::vector<ConfigurationSummary> ranked;
  ranked.reserve(summaries.size());
  for (const auto& e : sweeps::rank(scores, sweeps::metric_direction(metric))) {
    ranked.push_back(std::move(summaries[e.index]));
    ranked.back().score = e.score;
    ranked.back().rank = e.rank;
  }
  return ranked;
}

Document build_sweep_report(const SweepReportInput& input, const SweepReportOptions& options) {
  if (input.trials.empty()) throw Error("a sweep report needs at least one trial");
  const std::string horizon = rank_horizon_of(input, options);
  const std::string& metric = options.rank_metric;
  const auto summaries = summarize_configurations(input, options);

  Document document;
  document.title = input.title.empty() ? "Sweep report" : input.title;

  std::set<int> folds;
  std::set<std::int64_t> seeds;
  for (const auto& t : input.trials) {
    folds.insert(t.fold);
    seeds.insert(t.seed);
  }
  const auto& best = summaries.front();
  Section summary{"Summary", {}};
  std::string horizons;
  for (const auto& h : input.horizons) horizons += (horizons.empty() ? "" : ", ") + h;
  summary.blocks.emplace_back(Paragraph{
      format_int(static_cast<std::int64_t>(summaries.size())) + " configurations, " +
      format_int(static_cast<std::int64_t>(input.trials.size())) + " trials over " +
      format_int(static_cast<std::int64_t>(folds.size())) +
      (folds.size() == 1 ? " fold and " : " folds and ") +
      format_int(static_cast<std::int64_t>(seeds.size())) +
      (seeds.size() == 1 ? " seed; horizons " : " seeds; horizons ") + horizons +
      " (seconds; inf = pure simulation). Ranked by the mean " + metric_name(metric) + " at " +
      horizon_title(horizon) + ", averaged over outputs. Best: " + best.configuration + " (" +
      format_fixed(best.score, 2) + (metric_unit(metric).empty() ? "" : " " + metric_unit(metric)) +
      ", " + format_int(best.parameters) + " parameters)" +
      (best.beaten_by_naive ? ", which a naive baseline beats on at least one output and horizon."
                            : ".")});
  document.sections.push_back(std::move(summary));

  Section architectures{"Architectures", {}};
  architectures.blocks.emplace_back(architecture_table(input, summaries, horizon, metric));
  document.sections.push_back(std::move(architectures));

  if (summaries.size() > 1) {
    Section comparison{"Statistical comparison", {}};
    Comparison c = wilcoxon_table(input, summaries, horizon, metric);
    std::string methods;
    for (auto m : c.methods) methods += (methods.empty() ? "" : " and ") + to_string(m);
    comparison.blocks.emplace_back(Paragraph{
        "Test used: Wilcoxon signed-rank, two-sided, " + methods +
        ". With five pairs the smallest possible exact two-sided p is 0.0625, which is why the "
        "pairs are (fold, seed) and not folds alone."});
    comparison.blocks.emplace_back(std::move(c.table));
    document.sections.push_back(std::move(comparison));
  }

  if (!input.transfer.empty()) {
    Section transfer{"Transfer between missions", {}};
    transfer.blocks.emplace_back(transfer_table(input, horizon, metric));
    document.sections.push_back(std::move(transfer));
  }

  int left_out = 0;
  Figure heatmaps = heatmap_figure(summaries, options, horizon, metric, left_out);
  if (!heatmaps.panels.empty()) {
    Section section{"Accuracy over P and Q", {}};
    section.blocks.emplace_back(std::move(heatmaps));
    if (left_out > 0) {
      section.blocks.emplace_back(Paragraph{
          format_int(left_out) + " configurations without the options " + options.p_option + ", " +
          options.q_option + " and " + options.hidden_option + " are not in the heatmaps."});
    }
    document.sections.push_back(std::move(section));
  }

  std::vector<std::size_t> front;
  Section size{"Accuracy against size", {}};
  size.blocks.emplace_back(pareto_figure(input, summaries, horizon, metric, front));
  std::string members;
  for (std::size_t i : front) {
    members += (members.empty() ? "" : "; ") + summaries[i].configuration + " (" +
               format_int(summaries[i].parameters) + " parameters, " +
               format_fixed(summaries[i].score, 2) + ")";
  }
  size.blocks.emplace_back(Paragraph{"Pareto front, smallest first: " + members + "."});
  document.sections.push_back(std::move(size));

  bool any_curve = false;
  Figure curves = learning_figure(input, summaries, options.learning_curves, any_curve);
  if (any_curve) {
    Section section{"Learning curves", {}};
    section.blocks.emplace_back(std::move(curves));
    document.sections.push_back(std::move(section));
  }

  if (input.best_model) {
    // The model report's sections, under titles that say whose they are.
    const Document best_report = build_model_report(*input.best_model);
    for (const auto& s : best_report.sections) {
      if (s.title == "Provenance") continue;
      Section copy = s;
      if (s.title == "Summary") {
        copy.title = "Best configuration on held-out data";
      } else {
        copy.title = "Best configuration: " + s.title;
      }
      document.sections.push_back(std::move(copy));
    }
  }

  Section method{"Method", {}};
  method.blocks.emplace_back(Paragraph{
      "Per output, over the evaluated samples of each trial's held-out fold (warm-up excluded): "
      "RMSE = sqrt(1/N sum e^2) in the output's unit, with e = y_hat - y (angles wrapped to "
      "(-180, 180] deg); fit = 100 (1 - ||e|| / ||y - mean(y)||) % (MATLAB compare). A finite "
      "horizon H anchors each H-second window additively to the measured value at its start; "
      "inf is pure simulation (docs/evaluation.md). Mean \u00b1 std: the sample standard "
      "deviation (n - 1) over the trials of a configuration (folds and seeds), or over the folds "
      "of a baseline. Training time: the mean wall-clock seconds per trial."});
  document.sections.push_back(std::move(method));
  document.sections.push_back(provenance_section(input.provenance));
  return document;
}

}  // namespace anemone::reports
