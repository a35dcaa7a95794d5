#include "anemone/sweeps/results.hpp"

#include <cmath>
#include <limits>
#include <optional>

#include "anemone/analysis/model_file.hpp"
#include "anemone/analysis/pipeline.hpp"
#include "anemone/logger/dataset.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/sweeps/folds.hpp"
#include "anemone/sweeps/rank.hpp"
#include "anemone/sweeps/trial.hpp"

namespace anemone::sweeps {
namespace {

namespace an = anemone::analysis;

// Each mission's stored dataset of the sweep, loaded once with the settings of the sweep's
// models (every trial of a sweep reads the same dataset per mission).
class SweepData {
 public:
  SweepData(schema::Database& db, const SweepRecord& sweep)
      : missions_(db), sweep_(sweep), names_(current_mission_names(db, sweep)) {}

  // `name` as the sweep knows it; the data is read under the mission's current name.
  const an::SequenceSet& mission(const std::string& name, const an::DatasetSettings& settings) {
    auto it = data_.find(name);
    if (it == data_.end()) {
      const auto now = names_.find(name);
      it = data_
               .emplace(name,
                        an::load_sequences(missions_, {now == names_.end() ? name : now->second},
                                           settings, sweep_.datasets.value(name, std::string())))
               .first;
    }
    return it->second;
  }

  // A fold's test data: its test missions with its held-out exclusions, as the trial saw them.
  an::SequenceSet test_data(const Fold& fold, const an::DatasetSettings& settings) {
    an::SequenceSet all;
    for (const auto& m : fold.test_missions) all.append(mission(m, settings));
    return an::exclude_time(all, fold.test_exclude);
  }

 private:
  logger::MissionStore missions_;
  const SweepRecord& sweep_;
  std::map<std::string, std::string> names_;
  std::map<std::string, an::SequenceSet> data_;
};

an::ModelFile stored_model(TrialStore& store, const TrialRecord& trial) {
  return an::model_file_from_bytes(store.model(trial.key), "trial " + trial.key.substr(0, 12));
}

// The metrics of `output` on `data` at each horizon, in a trial's result["metrics"] form;
// `ensemble`: the models whose mean `output` is (the input-disturbance predictor re-simulates
// them), else `first` alone.
nlohmann::json metrics_at(const an::ModelFile& first, const an::SequenceSet& data,
                          const std::vector<an::Matrix>& output,
                          const std::vector<std::string>& horizons, const SweepSpec& spec,
                          const std::vector<an::ModelFile>* ensemble = nullptr) {
  nlohmann::json metrics = nlohmann::json::object();
  for (const auto& h : horizons) {
    const auto report =
        an::evaluate_output(first, data, output, an::parse_horizon(h), spec.warmup_s,
                            /*residual_tests=*/false, spec.predictor, spec.past_s, ensemble);
    const auto j = nlohmann::json::parse(an::report_to_json(report));
    for (const auto& [channel, m] : j["outputs"].items()) {
      metrics[h][channel] = {{"rmse", m["rmse"]},
                             {"fit_pct", m["fit_pct"]},
                             {"nrmse", m["nrmse"]},
                             {"max_abs", m["max_abs"]}};
    }
  }
  return metrics;
}

}  // namespace

nlohmann::json configuration_without_seed(const nlohmann::json& configuration) {
  nlohmann::json c = configuration;
  c.erase("seed");
  return c;
}

ConfigurationKey configuration_key(const nlohmann::json& configuration) {
  ConfigurationKey key;
  for (const auto& [name, value] : configuration.items()) {
    if (name != "seed") key[name] = value.is_string() ? value.get<std::string>() : value.dump();
  }
  return key;
}

std::string configuration_label(const nlohmann::json& configuration,
                                const std::vector<GridAxis>& grid) {
  std::string text;
  for (const auto& axis : grid) {
    text += (text.empty() ? "" : " ") + axis.option + "=" +
            configuration.value(axis.option, std::string("?"));
  }
  return text.empty() ? std::string("(fixed)") : text;
}

double rank_value(const nlohmann::json& metrics, const RankBy& rank) {
  if (!metrics.is_object()) return std::nan("");
  const auto& h = metrics.value(rank.horizon, nlohmann::json::object());
  std::vector<double> per_channel;
  for (const auto& [channel, m] : h.items()) {
    if (!m.contains(rank.metric) || !m[rank.metric].is_number()) return std::nan("");
    per_channel.push_back(m[rank.metric].get<double>());
  }
  return mean_score(per_channel);
}

std::vector<RankedConfiguration> rank_configurations(const std::vector<TrialRecord>& trials,
                                                     const RankBy& rank_by,
                                                     const std::vector<GridAxis>& grid) {
  std::vector<RankedConfiguration> rows;
  std::map<ConfigurationKey, std::size_t> index;
  for (const auto& t : trials) {
    ConfigurationKey key = configuration_key(t.configuration);
    auto it = index.find(key);
    if (it == index.end()) {
      RankedConfiguration row;
      row.configuration = configuration_without_seed(t.configuration);
      row.label = configuration_label(row.configuration, grid);
      row.key = key;
      it = index.emplace(std::move(key), rows.size()).first;
      rows.push_back(std::move(row));
    }
    RankedConfiguration& r = rows[it->second];
    if (t.state == TrialState::Done) {
      ++r.done;
      r.parameters = t.result.value("parameters", 0);
      r.seconds += t.result.value("seconds", 0.0);
      r.values.push_back(rank_value(t.result.value("metrics", nlohmann::json::object()), rank_by));
    } else if (t.state == TrialState::Failed) {
      ++r.failed;
    }
  }
  std::vector<std::vector<double>> values;
  values.reserve(rows.size());
  for (const auto& r : rows) values.push_back(r.values);
  std::vector<RankedConfiguration> ranked;
  ranked.reserve(rows.size());
  for (const auto& e : rank(values, metric_direction(rank_by.metric))) {
    ranked.push_back(std::move(rows[e.index]));
    ranked.back().score = e.score;
    ranked.back().rank = e.rank;
  }
  return ranked;
}

std::vector<EnsembleScore> seed_ensemble_scores(schema::Database& db, TrialStore& store,
                                                const SweepRecord& sweep, const SweepSpec& spec,
                                                const std::vector<TrialRecord>& trials) {
  // (configuration, fold) -> its done trials, in the order of `trials`.
  std::vector<std::pair<ConfigurationKey, int>> order;
  std::map<std::pair<ConfigurationKey, int>, std::vector<const TrialRecord*>> groups;
  for (const auto& t : trials) {
    if (t.state != TrialState::Done) continue;
    const std::pair<ConfigurationKey, int> key{configuration_key(t.configuration), t.fold_index};
    auto& members = groups[key];
    if (members.empty()) order.push_back(key);
    members.push_back(&t);
  }
  SweepData data(db, sweep);
  std::vector<EnsembleScore> scores;
  for (const auto& key : order) {
    const auto& members = groups[key];
    EnsembleScore s;
    s.configuration = configuration_without_seed(members.front()->configuration);
    s.label = configuration_label(s.configuration, spec.grid);
    s.fold = key.second;
    s.members = static_cast<int>(members.size());
    if (members.size() == 1) {
      s.metrics = members.front()->result.value("metrics", nlohmann::json::object());
    } else {
      std::vector<an::ModelFile> models;
      for (const auto* t : members) models.push_back(stored_model(store, *t));
      const an::SequenceSet test =
          data.test_data(Fold::from_json(members.front()->fold), models.front().dataset);
      const auto output =
          an::model_output(models, test, an::EvalMode::Simulation, {}, spec.warmup_s);
      s.metrics = metrics_at(models.front(), test, output, spec.horizons, spec, &models);
    }
    scores.push_back(std::move(s));
  }
  return scores;
}

std::map<std::string, std::string> current_mission_names(schema::Database& db,
                                                         const SweepRecord& sweep) {
  logger::MissionStore store(db);
  std::map<std::string, std::string> names;
  for (const auto& [name, hash] : sweep.datasets.items()) {
    const auto holder = hash.is_string()
                            ? logger::mission_holding_dataset(store, hash.get<std::string>(), name)
                            : std::nullopt;
    names[name] = holder.value_or(name);
  }
  return names;
}

an::SequenceSet fold_test_data(schema::Database& db, const SweepRecord& sweep, const Fold& fold,
                               const an::DatasetSettings& settings) {
  SweepData data(db, sweep);
  return data.test_data(fold, settings);
}

std::vector<TransferRow> transfer_table(schema::Database& db, TrialStore& store,
                                        const SweepRecord& sweep, const SweepSpec& spec,
                                        const std::vector<TrialRecord>& trials) {
  std::vector<TransferRow> table;
  if (!spec.per_mission) return table;
  SweepData data(db, sweep);
  for (const auto& group : spec.missions) {
    std::vector<TrialRecord> done;
    for (const auto& t : trials) {
      if (t.state == TrialState::Done && t.fold.value("group", "") == group) done.push_back(t);
    }
    const auto ranked = rank_configurations(done, spec.rank_by, spec.grid);
    if (ranked.empty()) continue;
    const RankedConfiguration& best = ranked.front();
    TransferRow row;
    row.trained_on = group;
    row.configuration = best.configuration;
    row.label = best.label;
    for (const auto& other : spec.missions) {
      if (other == group) {
        row.scores[other] = best.score;
        continue;
      }
      double sum = 0;
      int n = 0;
      for (const auto& t : done) {
        if (configuration_key(t.configuration) != best.key) continue;
        const an::ModelFile model = stored_model(store, t);
        const an::SequenceSet& mission = data.mission(other, model.dataset);
        const auto output =
            an::model_output({model}, mission, an::EvalMode::Simulation, {}, spec.warmup_s);
        try {
          sum += rank_value(metrics_at(model, mission, output, {spec.rank_by.horizon}, spec),
                            spec.rank_by);
          ++n;
        } catch (const Error&) {
          // A mission too short to score (evaluate_output: fewer than 2 samples) has no value.
        }
      }
      row.scores[other] = n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
    }
    table.push_back(std::move(row));
  }
  return table;
}

}  // namespace anemone::sweeps
