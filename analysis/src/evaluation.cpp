// The evaluation protocol (contract in evaluation.hpp, worked example in docs/evaluation.md).

#include "anemone/analysis/evaluation.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <ostream>

#include "anemone/analysis/arx.hpp"
#include "anemone/logger/dataset.hpp"
#include "anemone/logger/export.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::analysis {
namespace {

std::int64_t to_samples(double seconds, double rate_hz) {
  return static_cast<std::int64_t>(std::llround(seconds * rate_hz));
}

void check_segments(const std::vector<Eigen::MatrixXd>& measured,
                    const std::vector<Eigen::MatrixXd>& model, const char* what) {
  if (measured.size() != model.size()) {
    throw Error(std::string("evaluation: ") + std::to_string(measured.size()) +
                " measured segments but " + std::to_string(model.size()) + " " + what +
                " segments");
  }
  for (std::size_t s = 0; s < measured.size(); ++s) {
    if (measured[s].rows() != model[s].rows() || measured[s].cols() != model[s].cols()) {
      throw Error(std::string("evaluation: segment ") + std::to_string(s) + " is " +
                  std::to_string(measured[s].rows()) + "x" + std::to_string(measured[s].cols()) +
                  " measured but " + std::to_string(model[s].rows()) + "x" +
                  std::to_string(model[s].cols()) + " " + what + " (samples x outputs)");
    }
  }
}

std::vector<OutputReport> output_reports(const std::vector<OutputChannel>& channels,
                                         const std::vector<ChannelMetrics>& metrics) {
  std::vector<OutputReport> out;
  for (std::size_t c = 0; c < channels.size(); ++c) out.push_back({channels[c], metrics[c]});
  return out;
}

}  // namespace

void ProtocolOptions::validate() const {
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) {
    throw Error("evaluation: the rate must be a positive number of hertz, got " +
                format_double(rate_hz));
  }
  if (!(horizon_s > 0.0)) {
    throw Error("evaluation: the horizon must be a positive number of seconds or inf, got " +
                format_double(horizon_s));
  }
  if (!infinite() && !(horizon_s * rate_hz < 1e15)) {
    throw Error("evaluation: a horizon of " + format_double(horizon_s) + " s at " +
                format_double(rate_hz) +
                " Hz is longer than any data (give inf for pure simulation)");
  }
  if (!infinite() && horizon_samples() < 1) {
    throw Error("evaluation: a horizon of " + format_double(horizon_s) + " s at " +
                format_double(rate_hz) + " Hz is less than one sample");
  }
  if (!(past_s >= 0.0) || !std::isfinite(past_s)) {
    throw Error(
        "evaluation: the past of the disturbance predictor (--past) must be a finite "
        "number of seconds >= 0, got " +
        format_double(past_s));
  }
  if (!(warmup_s >= 0.0) || !std::isfinite(warmup_s)) {
    throw Error("evaluation: the warm-up must be a finite number of seconds >= 0, got " +
                format_double(warmup_s));
  }
}

std::int64_t ProtocolOptions::horizon_samples() const {
  return infinite() ? 0 : to_samples(horizon_s, rate_hz);
}

std::int64_t ProtocolOptions::warmup_samples() const { return to_samples(warmup_s, rate_hz); }

std::int64_t ProtocolOptions::past_samples() const {
  return past_s > 0.0 ? to_samples(past_s, rate_hz) : horizon_samples();
}

Predictor parse_predictor(std::string_view text) {
  if (text == "anchor") return Predictor::Anchor;
  if (text == "disturbance") return Predictor::Disturbance;
  if (text == "input-disturbance") return Predictor::InputDisturbance;
  throw Error("unknown predictor '" + std::string(text) +
              "': expected anchor, disturbance or input-disturbance");
}

std::string to_string(Predictor predictor) {
  switch (predictor) {
    case Predictor::Disturbance:
      return "disturbance";
    case Predictor::InputDisturbance:
      return "input-disturbance";
    case Predictor::Anchor:
      break;
  }
  return "anchor";
}

std::vector<HorizonWindow> make_windows(std::int64_t samples, std::int64_t horizon_samples) {
  std::vector<HorizonWindow> windows;
  if (samples <= 0) return windows;
  if (horizon_samples <= 0) return {HorizonWindow{0, samples}};
  for (std::int64_t begin = 0; begin < samples; begin += horizon_samples) {
    windows.push_back({begin, std::min(samples, begin + horizon_samples)});
  }
  return windows;
}

Eigen::MatrixXd anchor(const Eigen::MatrixXd& measured, const Eigen::MatrixXd& model,
                       std::int64_t horizon_samples) {
  if (horizon_samples <= 0) return model;
  Eigen::MatrixXd reported(model.rows(), model.cols());
  for (const HorizonWindow& w : make_windows(model.rows(), horizon_samples)) {
    const Eigen::Index k0 = w.begin;
    const Eigen::Index len = w.end - w.begin;
    // y_rep(k) = y_model(k) - y_model(k0) + y(k0): the offset is per channel, per window.
    const Eigen::RowVectorXd offset = measured.row(k0) - model.row(k0);
    reported.middleRows(k0, len) = model.middleRows(k0, len).rowwise() + offset;
  }
  return reported;
}

Eigen::MatrixXd anchor_with_disturbance(const Eigen::MatrixXd& measured,
                                        const Eigen::MatrixXd& model, std::int64_t horizon_samples,
                                        std::int64_t past_samples, Eigen::MatrixXd* rate) {
  Eigen::MatrixXd reported = anchor(measured, model, horizon_samples);
  if (rate) rate->setZero(model.rows(), model.cols());
  if (horizon_samples <= 0) return reported;
  for (const HorizonWindow& w : make_windows(model.rows(), horizon_samples)) {
    const Eigen::Index k0 = w.begin;
    const Eigen::Index first = std::max<Eigen::Index>(0, k0 - past_samples);
    for (Eigen::Index c = 0; c < model.cols(); ++c) {
      // Least squares of e(j) = a + b (j - k0) over the finite past samples j = first .. k0.
      double n = 0, st = 0, se = 0, stt = 0, ste = 0;
      for (Eigen::Index j = first; j <= k0; ++j) {
        const double e = measured(j, c) - model(j, c);
        if (!std::isfinite(e)) continue;
        const double t = static_cast<double>(j - k0);
        n += 1;
        st += t;
        se += e;
        stt += t * t;
        ste += t * e;
      }
      const double den = n * stt - st * st;
      const double b = n >= 2 && den > 0 ? (n * ste - st * se) / den : 0.0;
      for (Eigen::Index k = k0; k < w.end; ++k) {
        reported(k, c) += b * static_cast<double>(k - k0);
        if (rate) (*rate)(k, c) = b;
      }
    }
  }
  return reported;
}

namespace {

// The input-disturbance fit of one window (the protocol in evaluation.hpp): the past's anchored
// residuals in output scales, and the ridge, as functions of c in input scales.
class InputDisturbanceFit {
 public:
  InputDisturbanceFit(const Eigen::MatrixXd& measured, WindowSimulator& simulator,
                      std::size_t segment, Eigen::Index lead, Eigen::Index first, Eigen::Index k0,
                      Eigen::Index end, const std::vector<bool>& is_angle)
      : measured_(measured),
        simulator_(simulator),
        segment_(segment),
        lead_(lead),
        first_(first),
        k0_(k0),
        end_(end),
        is_angle_(is_angle),
        input_scale_(simulator.input_scale()),
        output_scale_(simulator.output_scale()) {}

  // The re-simulated output over [lead, end) with c (input scales) added to the inputs.
  Eigen::MatrixXd run(const Eigen::VectorXd& c) const {
    const Eigen::RowVectorXd offset = c.transpose().cwiseProduct(input_scale_);
    return simulator_.simulate(segment_, lead_, end_, offset);
  }

  // Residuals over j = first + 1 .. k0 and outputs; a non-finite measurement gives 0.
  Eigen::VectorXd residuals(const Eigen::MatrixXd& run) const {
    const Eigen::Index n = k0_ - first_;
    const Eigen::Index outputs = measured_.cols();
    Eigen::VectorXd r(n * outputs);
    const Eigen::Index f = first_ - lead_;  // row of `first` in the run
    for (Eigen::Index j = 1; j <= n; ++j) {
      for (Eigen::Index o = 0; o < outputs; ++o) {
        double e = (measured_(first_ + j, o) - measured_(first_, o)) - (run(f + j, o) - run(f, o));
        if (is_angle_.size() > static_cast<std::size_t>(o) && is_angle_[o])
          e = std::remainder(e, 360.0);
        r((j - 1) * outputs + o) = std::isfinite(e) ? e / output_scale_(o) : 0.0;
      }
    }
    return r;
  }

  double ridge() const { return kInputDisturbanceRidge * static_cast<double>(k0_ - first_); }
  double cost(const Eigen::VectorXd& r, const Eigen::VectorXd& c) const {
    return r.squaredNorm() + ridge() * c.squaredNorm();
  }

 private:
  const Eigen::MatrixXd& measured_;
  WindowSimulator& simulator_;
  std::size_t segment_;
  Eigen::Index lead_, first_, k0_, end_;
  const std::vector<bool>& is_angle_;
  Eigen::RowVectorXd input_scale_, output_scale_;
};

struct FittedWindow {
  Eigen::VectorXd c;    // input scales
  Eigen::MatrixXd run;  // [lead, end) with c
};

// Gauss-Newton from the better of c = 0 and `start`, forward-difference Jacobian, a step kept
// only when it lowers the cost (halved up to twice otherwise).
FittedWindow fit_input_disturbance(const InputDisturbanceFit& fit, const Eigen::VectorXd& start) {
  constexpr double kStep = 1e-4;  // finite-difference step in input scales
  FittedWindow best{Eigen::VectorXd::Zero(start.size()), {}};
  best.run = fit.run(best.c);
  Eigen::VectorXd r = fit.residuals(best.run);
  double cost = fit.cost(r, best.c);
  // Keeps `c` as the best when it lowers the cost.
  auto try_candidate = [&](const Eigen::VectorXd& c) {
    Eigen::MatrixXd run = fit.run(c);
    Eigen::VectorXd rc = fit.residuals(run);
    const double cc = fit.cost(rc, c);
    if (!(cc < cost)) return false;
    best = {c, std::move(run)};
    r = std::move(rc);
    cost = cc;
    return true;
  };
  if (start.size() > 0 && start.squaredNorm() > 0.0) try_candidate(start);
  const Eigen::Index n = start.size();
  for (int it = 0; it < kInputDisturbanceIterations; ++it) {
    Eigen::MatrixXd J(r.size(), n);
    for (Eigen::Index i = 0; i < n; ++i) {
      Eigen::VectorXd c = best.c;
      c(i) += kStep;
      J.col(i) = (fit.residuals(fit.run(c)) - r) / kStep;
    }
    Eigen::MatrixXd A = J.transpose() * J;
    A.diagonal().array() += fit.ridge();
    const Eigen::VectorXd g = J.transpose() * r + fit.ridge() * best.c;
    Eigen::VectorXd step = -A.ldlt().solve(g);
    bool improved = false;
    for (int halving = 0; halving < 3 && !improved; ++halving, step /= 2.0) {
      const Eigen::VectorXd c = best.c + step;
      if (!c.allFinite()) break;
      improved = try_candidate(c);
    }
    if (!improved || step.norm() < 1e-6) break;
  }
  return best;
}

}  // namespace

Eigen::MatrixXd anchor_with_input_disturbance(
    const Eigen::MatrixXd& measured, const Eigen::MatrixXd& model, std::int64_t horizon_samples,
    std::int64_t past_samples, WindowSimulator& simulator, std::size_t segment,
    const std::vector<bool>& is_angle, Eigen::MatrixXd* offsets) {
  Eigen::MatrixXd reported = anchor(measured, model, horizon_samples);
  const Eigen::Index inputs = simulator.input_scale().size();
  if (offsets) offsets->setZero(model.rows(), inputs);
  if (horizon_samples <= 0) return reported;
  const Eigen::Index earliest = std::max<std::int64_t>(0, simulator.earliest(segment));
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(inputs);
  for (const HorizonWindow& w : make_windows(model.rows(), horizon_samples)) {
    const Eigen::Index k0 = w.begin;
    const Eigen::Index first = std::max<Eigen::Index>(earliest, k0 - past_samples);
    if (k0 - first < 2) continue;  // too short a past: the anchored free run
    const Eigen::Index lead = std::max<Eigen::Index>(earliest, first - past_samples);
    const InputDisturbanceFit fit(measured, simulator, segment, lead, first, k0, w.end, is_angle);
    const FittedWindow fitted = fit_input_disturbance(fit, previous);
    previous = fitted.c;
    const Eigen::Index r0 = k0 - lead;  // row of k0 in the run
    const Eigen::Index len = w.end - k0;
    reported.middleRows(k0, len) =
        (fitted.run.middleRows(r0, len).rowwise() - fitted.run.row(r0)).rowwise() +
        measured.row(k0);
    if (offsets) {
      const Eigen::RowVectorXd c = fitted.c.transpose().cwiseProduct(simulator.input_scale());
      offsets->middleRows(k0, len).rowwise() = c;
    }
  }
  return reported;
}

SampleMask evaluated_mask(std::int64_t samples, std::int64_t warmup_samples) {
  SampleMask mask = SampleMask::Constant(samples, true);
  mask.head(std::min(samples, std::max<std::int64_t>(0, warmup_samples))).setConstant(false);
  return mask;
}

ProtocolOutput apply_protocol(const std::vector<Eigen::MatrixXd>& measured,
                              const std::vector<Eigen::MatrixXd>& model_free_run,
                              const ProtocolOptions& options, bool anchored,
                              WindowSimulator* simulator, const std::vector<bool>& is_angle) {
  options.validate();
  check_segments(measured, model_free_run, "model");
  const std::int64_t h = anchored ? options.horizon_samples() : 0;
  const std::int64_t w = options.warmup_samples();
  if (anchored && options.input_disturbance() && !simulator) {
    throw Error(
        "evaluation: the input-disturbance predictor re-simulates the model; it needs "
        "the model, not only its output");
  }
  ProtocolOutput out;
  for (std::size_t s = 0; s < measured.size(); ++s) {
    if (anchored && options.input_disturbance()) {
      Eigen::MatrixXd offsets;
      out.reported.push_back(anchor_with_input_disturbance(measured[s], model_free_run[s], h,
                                                           options.past_samples(), *simulator, s,
                                                           is_angle, &offsets));
      out.input_disturbance.push_back(std::move(offsets));
    } else if (anchored && options.disturbance()) {
      Eigen::MatrixXd rate;
      out.reported.push_back(anchor_with_disturbance(measured[s], model_free_run[s], h,
                                                     options.past_samples(), &rate));
      out.disturbance.push_back(rate * options.rate_hz);
    } else {
      out.reported.push_back(anchor(measured[s], model_free_run[s], h));
    }
    out.evaluated.push_back(evaluated_mask(measured[s].rows(), w));
    out.windows += static_cast<std::int64_t>(
        make_windows(measured[s].rows(), options.horizon_samples()).size());
    out.evaluated_samples += out.evaluated.back().count();
  }
  return out;
}

void write_predictions_csv(std::ostream& out, const std::vector<std::string>& output_names,
                           const std::vector<std::int64_t>& segment_ids,
                           const std::vector<double>& segment_start_s, double rate_hz,
                           const std::vector<Eigen::MatrixXd>& measured,
                           const ProtocolOutput& protocol,
                           const std::vector<std::string>& input_names) {
  const std::size_t n = measured.size();
  if (segment_ids.size() != n || segment_start_s.size() != n || protocol.reported.size() != n ||
      protocol.evaluated.size() != n) {
    throw Error("predictions CSV: " + std::to_string(n) + " measured segments but " +
                std::to_string(segment_ids.size()) + " ids, " +
                std::to_string(segment_start_s.size()) + " start times, " +
                std::to_string(protocol.reported.size()) + " reported segments");
  }
  const bool disturbance = !protocol.disturbance.empty();
  if (disturbance && protocol.disturbance.size() != n)
    throw Error("predictions CSV: the disturbance does not match the segments");
  const bool input_disturbance = !protocol.input_disturbance.empty();
  if (input_disturbance && protocol.input_disturbance.size() != n)
    throw Error("predictions CSV: the input disturbance does not match the segments");
  out << "segment,time_s,warmup";
  for (const std::string& name : output_names) {
    out << ',' << logger::csv_field(name) << ',' << logger::csv_field(name + "_model");
    if (disturbance) out << ',' << logger::csv_field(name + "_disturbance");
  }
  if (input_disturbance) {
    for (const std::string& name : input_names)
      out << ',' << logger::csv_field(name + "_disturbance");
  }
  out << '\n';
  for (std::size_t s = 0; s < n; ++s) {
    const Eigen::MatrixXd& y = measured[s];
    const Eigen::MatrixXd& rep = protocol.reported[s];
    if (y.cols() != static_cast<Eigen::Index>(output_names.size()) || rep.rows() != y.rows() ||
        rep.cols() != y.cols() || protocol.evaluated[s].size() != y.rows()) {
      throw Error("predictions CSV: segment " + std::to_string(s) + " does not match " +
                  std::to_string(output_names.size()) + " outputs");
    }
    if (input_disturbance &&
        (protocol.input_disturbance[s].rows() != y.rows() ||
         protocol.input_disturbance[s].cols() != static_cast<Eigen::Index>(input_names.size()))) {
      throw Error("predictions CSV: segment " + std::to_string(s) +
                  "'s input disturbance does not match " + std::to_string(input_names.size()) +
                  " inputs");
    }
    for (Eigen::Index k = 0; k < y.rows(); ++k) {
      // The same time formula as logger::Segment (start + k / rate), not an accumulated sum.
      out << format_int(segment_ids[s]) << ','
          << format_double(logger::grid_time_s(segment_start_s[s], rate_hz, k)) << ','
          << (protocol.evaluated[s](k) ? '0' : '1');
      for (Eigen::Index c = 0; c < y.cols(); ++c) {
        out << ',' << format_double(y(k, c)) << ',' << format_double(rep(k, c));
        if (disturbance) out << ',' << format_double(protocol.disturbance[s](k, c));
      }
      if (input_disturbance) {
        for (Eigen::Index i = 0; i < protocol.input_disturbance[s].cols(); ++i)
          out << ',' << format_double(protocol.input_disturbance[s](k, i));
      }
      out << '\n';
    }
  }
}

EvaluationReport evaluate(const EvaluationInput& input, const BaselineModels& baselines,
                          const EvaluationOptions& options) {
  const ProtocolOptions& protocol = options.protocol;
  protocol.validate();
  check_segments(input.measured, input.model, "model");
  if (input.inputs.size() != input.measured.size()) {
    throw Error("evaluation: " + std::to_string(input.inputs.size()) + " input segments but " +
                std::to_string(input.measured.size()) + " measured segments");
  }
  for (std::size_t s = 0; s < input.measured.size(); ++s) {
    if (input.measured[s].cols() != static_cast<Eigen::Index>(input.outputs.size())) {
      throw Error("evaluation: segment " + std::to_string(s) + " has " +
                  std::to_string(input.measured[s].cols()) + " output columns for " +
                  std::to_string(input.outputs.size()) + " output channels");
    }
    if (input.inputs[s].rows() != input.measured[s].rows() ||
        input.inputs[s].cols() != static_cast<Eigen::Index>(input.input_names.size())) {
      throw Error("evaluation: segment " + std::to_string(s) + " inputs are " +
                  std::to_string(input.inputs[s].rows()) + "x" +
                  std::to_string(input.inputs[s].cols()) + ", expected " +
                  std::to_string(input.measured[s].rows()) + "x" +
                  std::to_string(input.input_names.size()));
    }
  }
  if (options.residual_lags < 0) throw Error("evaluation: residual lags must be >= 0");

  std::vector<bool> is_angle;
  for (const OutputChannel& c : input.outputs) is_angle.push_back(c.is_angle);

  EvaluationReport report;
  report.rate_hz = protocol.rate_hz;
  report.horizon_s = protocol.horizon_s;
  report.warmup_s = protocol.warmup_s;
  report.predictor = protocol.from_past() ? protocol.predictor : Predictor::Anchor;
  report.past_s =
      protocol.from_past() ? static_cast<double>(protocol.past_samples()) / protocol.rate_hz : 0.0;
  report.horizon_samples = protocol.horizon_samples();
  report.warmup_samples = protocol.warmup_samples();
  report.segments = static_cast<std::int64_t>(input.measured.size());
  report.input_names = input.input_names;
  for (const Eigen::MatrixXd& y : input.measured) report.total_samples += y.rows();

  const ProtocolOutput model =
      apply_protocol(input.measured, input.model, protocol, true, input.simulator, is_angle);
  report.windows = model.windows;
  report.samples = model.evaluated_samples;
  report.outputs = output_reports(
      input.outputs, pooled_metrics(input.measured, model.reported, model.evaluated, is_angle));

  if (options.residual_tests) {
    for (std::size_t c = 0; c < input.outputs.size(); ++c) {
      report.residuals.push_back(residual_test(input.measured, model.reported, input.inputs,
                                               model.evaluated, static_cast<Eigen::Index>(c),
                                               is_angle[c], options.residual_lags));
    }
  }

  // The baselines stay themselves under either disturbance predictor: hold holds, and ARX is
  // its own k-step predictor from the measured outputs.
  ProtocolOptions baseline_protocol = protocol;
  baseline_protocol.predictor = Predictor::Anchor;
  for (BaselineRun& run : run_baselines(baselines, input.inputs, input.measured)) {
    ProtocolOutput out =
        apply_protocol(input.measured, run.free_run, baseline_protocol, run.anchored);
    if (run.name == kArxBaseline && protocol.from_past()) {
      for (std::size_t s = 0; s < input.measured.size(); ++s) {
        out.reported[s] = predict_arx_windows(*baselines.arx, input.inputs[s], input.measured[s],
                                              protocol.horizon_samples());
      }
    }
    BaselineReport b;
    b.name = run.name;
    b.anchored = run.anchored;
    b.outputs = output_reports(
        input.outputs, pooled_metrics(input.measured, out.reported, out.evaluated, is_angle));
    report.baselines.push_back(std::move(b));
  }
  if (baselines.arx) {
    for (const ArxChannel& ch : baselines.arx->channels) {
      report.arx_orders.push_back(describe(ch.orders));
    }
  }
  report.beaten_by = naive_baselines_beating(report);
  return report;
}

std::vector<std::vector<std::string>> naive_baselines_beating(const EvaluationReport& report) {
  std::vector<std::vector<std::string>> out(report.outputs.size());
  for (std::size_t c = 0; c < report.outputs.size(); ++c) {
    const double model_rmse = report.outputs[c].metrics.rmse;
    for (const BaselineReport& b : report.baselines) {
      if (b.name != kHoldBaseline && b.name != kTrainingMeanBaseline) continue;
      const double rmse = b.outputs[c].metrics.rmse;
      if (!std::isfinite(rmse)) continue;
      // A diverged model (inf or NaN RMSE) loses; otherwise strictly lower RMSE beats it.
      if (!std::isfinite(model_rmse) || rmse < model_rmse) out[c].push_back(b.name);
    }
  }
  return out;
}

}  // namespace anemone::analysis
