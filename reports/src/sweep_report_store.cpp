// The sweep report's input from the trial store: the one place that knows both the trial
// result JSON (sweeps/trial.cpp) and the report's plain structs.
#include <algorithm>
#include <cmath>
#include <limits>

#include "anemone/analysis/model_file.hpp"
#include "anemone/reports/sweep_report.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/sweeps/results.hpp"
#include "anemone/sweeps/spec.hpp"
#include "anemone/sweeps/store.hpp"

namespace anemone::reports {
namespace {

double number(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>()
                                               : std::numeric_limits<double>::quiet_NaN();
}

HorizonScores scores(const nlohmann::json& metrics) {
  HorizonScores out;
  for (const auto& [h, per] : metrics.items()) {
    for (const auto& [channel, m] : per.items()) {
      out[h][channel] = {number(m, "rmse"), number(m, "nrmse"), number(m, "fit_pct"),
                         number(m, "max_abs")};
    }
  }
  return out;
}

// The best configuration's seed ensemble on the fold where its ensemble score is the median of
// its folds (the lower one of an even count): a typical fold, not the luckiest.
ModelReportInput best_on_held_out(schema::Database& db, sweeps::TrialStore& store,
                                  const sweeps::SweepRecord& sweep, const sweeps::SweepSpec& spec,
                                  const std::vector<sweeps::TrialRecord>& trials,
                                  const std::vector<sweeps::EnsembleScore>& ensembles,
                                  const ConfigurationSummary& best) {
  std::vector<std::pair<double, int>> folds;  // (ensemble score, fold)
  for (const auto& e : ensembles) {
    if (e.label == best.configuration)
      folds.emplace_back(sweeps::rank_value(e.metrics, spec.rank_by), e.fold);
  }
  std::sort(folds.begin(), folds.end(), [](const auto& a, const auto& b) {
    if (std::isnan(a.first) != std::isnan(b.first)) return std::isnan(b.first);
    return a.first < b.first;
  });
  const int fold = folds.at((folds.size() - 1) / 2).second;
  std::vector<analysis::ModelFile> models;
  const sweeps::TrialRecord* first = nullptr;
  std::string seeds;
  for (const auto& t : trials) {
    if (t.state != sweeps::TrialState::Done || t.fold_index != fold ||
        sweeps::configuration_label(t.configuration, spec.grid) != best.configuration)
      continue;
    if (!first) first = &t;
    models.push_back(analysis::model_file_from_bytes(store.model(t.key), "trial " + t.key));
    seeds += (seeds.empty() ? "" : ", ") + std::to_string(t.seed);
  }
  const sweeps::Fold f = sweeps::Fold::from_json(first->fold);
  const analysis::SequenceSet data = sweeps::fold_test_data(db, sweep, f, models.front().dataset);
  std::vector<double> horizons;
  for (const auto& h : spec.horizons) horizons.push_back(analysis::parse_horizon(h));
  ModelReportInput input =
      model_report_input(models, data, horizons, spec.warmup_s, spec.predictor, spec.past_s);
  std::string missions;
  for (const auto& m : f.test_missions) missions += (missions.empty() ? "" : ", ") + m;
  input.model = best.configuration +
                (models.size() > 1 ? " (mean of seeds " + seeds + ")" : " (seed " + seeds + ")");
  input.mission = missions + ", held-out " + f.label;
  input.notes.push_back(
      "The best configuration, " + best.configuration + ", on the held-out data of fold " +
      std::to_string(fold + 1) + " (" + f.label + "), the fold with the median ensemble " +
      (spec.rank_by.metric == "fit_pct" ? "fit" : spec.rank_by.metric) + " at horizon " +
      spec.rank_by.horizon + " of its " + std::to_string(folds.size()) +
      " folds: the models trained on that fold's training data, simulated (never retrained)" +
      (models.size() > 1 ? ", their outputs averaged." : "."));
  return input;
}

}  // namespace

LoadedSweepReport load_sweep_report(schema::Database& db, const SweepReportRequest& request) {
  sweeps::TrialStore store(db);
  const sweeps::SweepRecord sweep = store.get_sweep(request.sweep_id);
  const sweeps::SweepSpec spec = sweeps::stored_spec(sweep);
  LoadedSweepReport loaded;
  SweepReportInput& in = loaded.input;
  in.title = "Sweep " + sweep.name + " (" + sweep.id + ")";
  in.horizons = spec.horizons;
  in.provenance = request.provenance;
  in.provenance.sweep_id = sweep.id;
  in.provenance.spec_text = sweep.spec_text;
  const auto names_now = sweeps::current_mission_names(db, sweep);
  for (const auto& [mission, hash] : sweep.datasets.items()) {
    const std::string& now = names_now.at(mission);
    std::string name = mission;
    if (now != mission) name.append(" (now ").append(now).append(")");
    in.provenance.dataset_hashes.push_back({name, hash.get<std::string>()});
  }
  // A sweep still running (or stopped) is reported from its done trials: said in the title.
  const sweeps::TrialCounts counts = store.counts(sweep.id);
  loaded.trials_left = counts.pending + counts.running;
  if (loaded.trials_left > 0) {
    in.title += " (unfinished: " + std::to_string(counts.done) + " of " +
                std::to_string(counts.total()) + " trials done)";
  }
  std::map<int, bool> fold_has_baselines;
  bool channels_known = false;
  const std::vector<sweeps::TrialRecord> trials = store.trials(sweep.id);
  for (const auto& t : trials) {
    if (t.state != sweeps::TrialState::Done) continue;
    if (!channels_known) {
      // Channel names and units from the first done trial's model.
      const auto model = analysis::model_file_from_bytes(store.model(t.key), "trial " + t.key);
      for (const auto& c : model.normalization.output_channels)
        in.outputs.push_back({c.name, c.unit});
      channels_known = true;
    }
    TrialResult r;
    for (const auto& axis : spec.grid)
      r.options[axis.option] = t.configuration.value(axis.option, std::string());
    r.configuration = sweeps::configuration_label(t.configuration, spec.grid);
    r.fold = t.fold_index;
    r.seed = static_cast<std::int64_t>(t.seed);
    r.parameters = t.result.value("parameters", 0);
    r.training_s = t.result.value("train_seconds", t.result.value("seconds", 0.0));
    r.metrics = scores(t.result.value("metrics", nlohmann::json::object()));
    if (t.curve.is_object()) {
      const auto& train = t.curve["train"];
      const auto& val = t.curve["val"];
      for (std::size_t e = 0; e < train.size(); ++e) {
        r.curve.epoch.push_back(static_cast<double>(e + 1));
        r.curve.training_loss.push_back(train[e].is_number() ? train[e].get<double>() : NAN);
        r.curve.validation_loss.push_back(
            e < val.size() && val[e].is_number() ? val[e].get<double>() : NAN);
      }
    }
    in.trials.push_back(std::move(r));
    if (!fold_has_baselines[t.fold_index]) {
      fold_has_baselines[t.fold_index] = true;
      const nlohmann::json baselines = t.result.value("baselines", nlohmann::json::object());
      for (const auto& [name, metrics] : baselines.items()) {
        in.baselines.push_back({name, t.fold_index, scores(metrics)});
      }
    }
  }
  if (in.trials.empty()) {
    const auto failed = std::find_if(trials.begin(), trials.end(), [](const auto& t) {
      return t.state == sweeps::TrialState::Failed;
    });
    const bool ended =
        !trials.empty() && std::all_of(trials.begin(), trials.end(), [](const auto& t) {
          return t.state == sweeps::TrialState::Failed;
        });
    if (ended) {  // running it again would do nothing
      throw Error("sweep " + sweep.id + " in " + db.path().string() + ": every trial failed (" +
                  failed->reason + "); nothing to report. anemone sweep results " + sweep.id +
                  " lists each trial's reason");
    }
    throw Error("sweep " + sweep.id + " in " + db.path().string() +
                " has no done trial yet: run it first (anemone sweep run)");
  }
  // Scores from the stored models (simulated, never retrained): the seed ensembles, and the
  // transfer table of a per-mission sweep.
  const std::vector<sweeps::EnsembleScore> ensembles =
      sweeps::seed_ensemble_scores(db, store, sweep, spec, trials);
  for (const auto& e : ensembles)
    in.ensembles.push_back({e.label, e.fold, e.members, scores(e.metrics)});
  if (spec.per_mission) {
    in.transfer_missions = spec.missions;
    for (const auto& row : sweeps::transfer_table(db, store, sweep, spec, trials))
      in.transfer.push_back({row.trained_on, row.label, row.scores});
  }
  loaded.options.rank_horizon = spec.rank_by.horizon;
  loaded.options.rank_metric = spec.rank_by.metric;
  loaded.options.p_option = "P";
  loaded.options.q_option = "Q";
  loaded.options.hidden_option = "hidden";
  in.best_model = best_on_held_out(db, store, sweep, spec, trials, ensembles,
                                   summarize_configurations(in, loaded.options).front());
  return loaded;
}

}  // namespace anemone::reports
