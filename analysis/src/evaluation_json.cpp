// EvaluationReport -> JSON. Kept apart from evaluation.cpp so that only this file sees
// nlohmann::json (a PRIVATE dependency of the analysis library).

#include <cmath>
#include <nlohmann/json.hpp>

#include "anemone/analysis/evaluation.hpp"

namespace anemone::analysis {
namespace {

using nlohmann::json;

// JSON has no NaN or infinity: a metric that does not exist is null.
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json metrics_json(const OutputReport& o) {
  const ChannelMetrics& m = o.metrics;
  return json{{"rmse", number(m.rmse)},       {"nrmse", number(m.nrmse)},
              {"ratio", number(m.ratio)},     {"fit_pct", number(m.fit_pct)},
              {"max_abs", number(m.max_abs)}, {"mean_error", number(m.mean_error)},
              {"samples", m.samples},         {"unit", o.channel.unit}};
}

json correlation_json(const Correlation& c) {
  json values = json::array();
  for (Eigen::Index i = 0; i < c.values.size(); ++i) values.push_back(number(c.values(i)));
  return json{{"lags", c.lags}, {"values", std::move(values)}, {"outside", c.outside}};
}

}  // namespace

std::string report_to_json(const EvaluationReport& r, int indent) {
  json doc;
  doc["horizon_s"] = number(r.horizon_s);  // null: infinite horizon (pure simulation)
  doc["warmup_s"] = number(r.warmup_s);
  doc["predictor"] = to_string(r.predictor);
  if (r.predictor != Predictor::Anchor) doc["past_s"] = number(r.past_s);
  doc["rate_hz"] = number(r.rate_hz);
  doc["horizon_samples"] = r.horizon_samples;
  doc["warmup_samples"] = r.warmup_samples;
  doc["segments"] = r.segments;
  doc["windows"] = r.windows;
  doc["samples"] = r.samples;
  doc["total_samples"] = r.total_samples;

  json outputs = json::object();
  json flags = json::object();
  for (std::size_t c = 0; c < r.outputs.size(); ++c) {
    json o = metrics_json(r.outputs[c]);
    const std::vector<std::string> beaten =
        c < r.beaten_by.size() ? r.beaten_by[c] : std::vector<std::string>{};
    o["beaten_by"] = beaten;
    if (!beaten.empty()) flags[r.outputs[c].channel.name] = beaten;
    outputs[r.outputs[c].channel.name] = std::move(o);
  }
  doc["outputs"] = std::move(outputs);
  doc["flags"] = std::move(flags);

  json baselines = json::object();
  for (const BaselineReport& b : r.baselines) {
    json per = json::object();
    for (const OutputReport& o : b.outputs) per[o.channel.name] = metrics_json(o);
    baselines[b.name] = std::move(per);
  }
  doc["baselines"] = std::move(baselines);

  json arx = json::object();
  for (std::size_t c = 0; c < r.arx_orders.size() && c < r.outputs.size(); ++c) {
    arx[r.outputs[c].channel.name] = r.arx_orders[c];
  }
  doc["arx_orders"] = std::move(arx);

  json residuals = json::object();
  for (std::size_t c = 0; c < r.residuals.size() && c < r.outputs.size(); ++c) {
    const ResidualTest& t = r.residuals[c];
    json cross = json::object();
    for (std::size_t j = 0; j < t.cross.size() && j < r.input_names.size(); ++j) {
      cross[r.input_names[j]] = correlation_json(t.cross[j]);
    }
    residuals[r.outputs[c].channel.name] = json{{"samples", t.samples},
                                                {"band", number(t.band)},
                                                {"auto", correlation_json(t.autocorrelation)},
                                                {"cross", std::move(cross)}};
  }
  doc["residuals"] = std::move(residuals);

  doc["formulas"] =
      json{{"error", "e = y_model - y, wrapped to (-180, 180] deg for angle channels"},
           {"rmse", "sqrt(mean(e^2)) over evaluated samples, channel unit"},
           {"nrmse", "rmse / std(y), std with 1/N"},
           {"ratio", "||e|| / ||y - mean(y)||"},
           {"fit_pct", "100 (1 - ||e|| / ||y - mean(y)||) (MATLAB compare)"},
           {"max_abs", "max |e|"},
           {"anchoring",
            "window from k0: y_rep(k) = y_model(k) - y_model(k0) + y(k0); none for "
            "an infinite horizon and for training_mean"},
           {"disturbance",
            "predictor disturbance: y_rep(k) = y_model(k) - y_model(k0) + y(k0) + b (k - k0), b "
            "the least-squares slope of y - y_model over the past round(past_s * rate_hz) "
            "samples up to k0; arx: its k-step predictor from the measured past; hold unchanged"},
           {"input_disturbance",
            "predictor input-disturbance: y_rep(k) = y_c(k) - y_c(k0) + y(k0), y_c the model "
            "re-simulated from its free-run state at k0 - 2 p with a constant c added to every "
            "input, c fitted by Gauss-Newton to the anchored error over the past p samples "
            "(output scales, ridge 1e-3 p |c / input scale|^2); arx and hold as for "
            "disturbance"},
           {"warmup", "the first round(warmup_s * rate_hz) samples of each segment are excluded"},
           {"residuals",
            "rho(tau) of r = y - y_rep, means removed, pairs within a segment, "
            "band +-2.576/sqrt(N)"},
           {"flag", "an output is flagged when hold or training_mean has a strictly lower rmse"}};
  return doc.dump(indent);
}

}  // namespace anemone::analysis
