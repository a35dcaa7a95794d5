#include "anemone/sweeps/retrain.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/sweeps/rank.hpp"
#include "anemone/sweeps/results.hpp"

namespace anemone::sweeps {
namespace {

namespace an = anemone::analysis;

// A TOML basic string (JSON's escapes are TOML's).
std::string toml_string(const std::string& text) { return nlohmann::json(text).dump(); }

std::string string_array(const std::vector<std::string>& items) {
  std::string out = "[";
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? ", " : "") + toml_string(items[i]);
  return out + "]";
}

// The grid numbers (1-based) of `spec`'s configurations, in configurations() order.
std::vector<int> grid_numbers(const SweepSpec& spec) {
  if (!spec.retrain_configurations.empty()) return spec.retrain_configurations;
  std::vector<int> out(spec.configurations().size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = static_cast<int>(i) + 1;
  return out;
}

}  // namespace

SweepSpec retrain_spec(const SweepRecord& parent, const std::vector<TrialRecord>& parent_trials,
                       const std::vector<std::string>& missions, int top,
                       const std::map<std::string, std::string>& current_names) {
  if (top < 1) throw Error("--top must be at least 1");
  if (missions.empty()) throw Error("give the new mission(s) with --mission");
  const SweepSpec p = stored_spec(parent);

  // The parent's configurations with a done trial, best first by the ranking `sweep results`
  // prints (rank_configurations); an unranked one (no number) only after every ranked one.
  const auto configs = p.configurations();
  const auto numbers = grid_numbers(p);
  std::map<ConfigurationKey, std::size_t> grid_index;
  for (std::size_t i = 0; i < configs.size(); ++i)
    grid_index[configuration_key(nlohmann::json(an::resolve_train_options(configs[i])))] = i;
  std::vector<std::size_t> order;
  for (const auto& c : rank_configurations(parent_trials, p.rank_by, p.grid)) {
    const auto it = grid_index.find(c.key);
    if (c.done > 0 && it != grid_index.end()) order.push_back(it->second);
  }
  if (order.empty()) throw Error("sweep " + parent.id + " has no done trial to retrain from");
  if (order.size() > static_cast<std::size_t>(top)) order.resize(static_cast<std::size_t>(top));

  // The missions of the new sweep.
  std::vector<std::string> data_missions = missions;
  std::vector<std::string> test_missions;
  if (p.scheme == CvScheme::TrainTest) {
    for (const auto& then : p.test_missions) {
      const auto it = current_names.find(then);
      const std::string& m = it == current_names.end() ? then : it->second;
      if (std::find(missions.begin(), missions.end(), m) != missions.end()) {
        throw Error("mission '" + m + "' is a test mission of sweep " + parent.id +
                    ": retrain on new missions, the test missions stay held out");
      }
      data_missions.push_back(m);
      test_missions.push_back(m);
    }
  }
  if (p.scheme == CvScheme::LeaveOneMissionOut && missions.size() < 2) {
    throw Error("sweep " + parent.id +
                " is cross-validated leave_one_mission_out: retrain on at least two missions");
  }

  // The spec, written as TOML: every value as the command line's text (which the spec reads
  // back to the same options), the grid axes in the parent's order.
  std::string name = p.name + " retrained on ";
  for (std::size_t i = 0; i < missions.size(); ++i) name += (i ? "," : "") + missions[i];
  std::string t = "# Written by anemone retrain: sweep " + parent.id + " (" + p.name +
                  "), its best configurations retrained on new missions.\n";
  t += "name = " + toml_string(name) + "\n\n[data]\nmissions = " + string_array(data_missions) +
       "\n";
  std::string train;
  for (const auto& [key, value] : p.fixed) {
    (is_dataset_option(key) ? t : train) += key + " = " + toml_string(value) + "\n";
  }
  if (!train.empty()) t += "\n[train]\n" + train;
  if (!p.grid.empty()) {
    t += "\n[grid]\n";
    for (const auto& axis : p.grid) t += axis.option + " = " + string_array(axis.values) + "\n";
  }
  t += "\n[cv]\nscheme = " + toml_string(std::string(to_string(p.scheme))) + "\n";
  t += "folds = " + std::to_string(p.folds) + "\nseeds = [";
  for (std::size_t i = 0; i < p.seeds.size(); ++i)
    t += (i ? ", " : "") + std::to_string(p.seeds[i]);
  t += "]\n";
  if (p.per_mission) t += "per_mission = true\n";
  if (p.scheme == CvScheme::TrainTest) {
    t += "train = " + string_array(missions) + "\ntest = " + string_array(test_missions) + "\n";
  }
  t += "\n[eval]\nhorizons = " + string_array(p.horizons) + "\n";
  if (p.warmup_s) t += "warmup = " + format_double(*p.warmup_s) + "\n";
  t += "\n[report]\nrank_by = { metric = " + toml_string(p.rank_by.metric) +
       ", horizon = " + toml_string(p.rank_by.horizon) + " }\n";
  t += "\n[retrain]\nparent = " + toml_string(parent.id) + "\nconfigurations = [";
  for (std::size_t i = 0; i < order.size(); ++i)
    t += (i ? ", " : "") + std::to_string(numbers[order[i]]);
  t += "]\n";
  return parse_sweep_spec(t, "retrain of sweep " + parent.id, ".");
}

InitTrials warm_start_trials(const SweepSpec& spec, const SweepSpec& parent_spec,
                             const std::vector<TrialRecord>& parent_trials) {
  InitTrials init;
  const Direction direction = metric_direction(parent_spec.rank_by.metric);
  const auto configs = spec.configurations();
  for (std::size_t c = 0; c < configs.size(); ++c) {
    for (std::uint64_t seed : spec.seeds) {
      auto given = configs[c];
      given["seed"] = std::to_string(seed);
      const nlohmann::json wanted(an::resolve_train_options(given));
      const TrialRecord* best = nullptr;
      double best_value = std::nan("");
      for (bool same_seed : {true, false}) {
        for (const auto& t : parent_trials) {
          if (t.state != TrialState::Done) continue;
          const bool match = same_seed ? t.configuration == wanted
                                       : configuration_without_seed(t.configuration) ==
                                             configuration_without_seed(wanted);
          if (!match) continue;
          const double v =
              rank_value(t.result.value("metrics", nlohmann::json::object()), parent_spec.rank_by);
          if (!best || better(v, best_value, direction)) {
            best = &t;
            best_value = v;
          }
        }
        if (best) break;
      }
      if (best) init[{static_cast<int>(c), seed}] = best->key;
    }
  }
  return init;
}

}  // namespace anemone::sweeps
