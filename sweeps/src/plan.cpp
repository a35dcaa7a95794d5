// sweep plan's estimate (plan.hpp).

#include "anemone/sweeps/plan.hpp"

#include <algorithm>
#include <chrono>

#include "anemone/analysis/random.hpp"
#include "anemone/analysis/workload.hpp"
#include "anemone/sweeps/results.hpp"

namespace anemone::sweeps {

SweepEstimate estimate_sweep(const PreparedSweep& p, int epochs) {
  const auto configs = p.spec.configurations();
  const Fold& fold = p.folds.front();
  const analysis::SequenceSet data =
      analysis::exclude_time(gather(p.data, fold.train_missions), fold.train_exclude);
  SweepEstimate c;
  std::vector<double> epoch_s;
  std::vector<int> parameters;
  std::vector<double> flops;
  std::vector<analysis::TrainJob> jobs;
  for (const auto& config : configs) {
    analysis::TrainJob job = analysis::make_train_job(config);
    job.options.threads = 1;
    const analysis::NetworkSpec spec = analysis::network_spec(job);
    flops.push_back(analysis::flops_per_step(spec));
    parameters.push_back(static_cast<int>(analysis::DynamicNetwork(spec).parameter_count()));
    jobs.push_back(job);
  }
  // The baselines are fitted once per fold (sweeps::BaselineCache): timed once, counted per fold.
  const auto fit_start = std::chrono::steady_clock::now();
  const std::string baselines =
      analysis::baselines_to_json(analysis::fit_baselines(data.inputs, data.outputs));
  c.per_fold_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - fit_start).count();
  // Seconds per epoch from the trainer's own epoch times (set-up excluded, counted below).
  auto time_epoch = [&](std::size_t i) {
    analysis::TrainJob job = jobs[i];
    job.options.epochs = epochs;
    job.options.patience = 0;
    analysis::ModelFile model = analysis::new_model(job, data, fold.train_missions, {}, &baselines);
    const analysis::TrainSummary s = analysis::fit_model(model, data);
    return s.seconds / std::max(1, s.epochs_run);
  };
  const std::size_t lo = std::min_element(flops.begin(), flops.end()) - flops.begin();
  const std::size_t hi = std::max_element(flops.begin(), flops.end()) - flops.begin();
  double t_lo = 0;
  {
    analysis::ModelFile model =
        analysis::new_model(jobs[lo], data, fold.train_missions, {}, &baselines);
    const analysis::TrainSummary s = analysis::fit_model(model, data);
    c.epoch_share =
        std::clamp(static_cast<double>(s.epochs_run) / jobs[lo].options.epochs, 0.0, 1.0);
    t_lo = s.seconds / std::max(1, s.epochs_run);
  }
  const double t_hi = hi == lo ? t_lo : time_epoch(hi);
  for (std::size_t i = 0; i < configs.size(); ++i) {
    const double f = flops[hi] > flops[lo] ? (flops[i] - flops[lo]) / (flops[hi] - flops[lo]) : 0;
    epoch_s.push_back(t_lo + f * (t_hi - t_lo));
  }
  // The fixed cost of a trial: its model set-up (normalization; the baselines come from the
  // fold's cache) and one free run of the test data, evaluated at every horizon.
  {
    const auto start = std::chrono::steady_clock::now();
    analysis::ModelFile model =
        analysis::new_model(jobs[lo], data, fold.train_missions, {}, &baselines);
    analysis::DynamicNetwork net(model.spec);
    analysis::Random random(1);
    net.initialize(random, model.options.init);
    model.parameters = net.parameters();
    const analysis::SequenceSet test =
        analysis::exclude_time(gather(p.data, fold.test_missions), fold.test_exclude);
    const auto out =
        analysis::model_output({model}, test, analysis::EvalMode::Simulation, {}, p.spec.warmup_s);
    for (const auto& h : p.spec.horizons) {
      analysis::evaluate_output(model, test, out, analysis::parse_horizon(h), p.spec.warmup_s);
    }
    c.fixed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  // Every trial runs its configuration's maximum epochs unless early stopping ends it sooner:
  // the upper bound, and the expected time at the calibration's share.
  const double trials = static_cast<double>(p.folds.size() * p.spec.seeds.size());
  for (std::size_t i = 0; i < configs.size(); ++i) {
    ConfigurationEstimate e;
    e.configuration = analysis::resolve_train_options(configs[i]);
    e.label = configuration_label(nlohmann::json(configs[i]), p.spec.grid);
    e.parameters = parameters[i];
    e.epochs = jobs[i].options.epochs;
    e.epoch_s = epoch_s[i];
    e.trial_s = e.epoch_s * e.epochs + c.fixed_s;
    c.upper_bound_cpu_s += e.trial_s * trials;
    c.expected_cpu_s += (e.epoch_s * e.epochs * c.epoch_share + c.fixed_s) * trials;
    c.configurations.push_back(std::move(e));
  }
  c.upper_bound_cpu_s += c.per_fold_s * static_cast<double>(p.folds.size());
  c.expected_cpu_s += c.per_fold_s * static_cast<double>(p.folds.size());
  return c;
}

}  // namespace anemone::sweeps
