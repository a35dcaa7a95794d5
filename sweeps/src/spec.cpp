#include "anemone/sweeps/spec.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <sstream>

#include "anemone/logger/toml_checker.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::sweeps {
namespace {

namespace an = anemone::analysis;

// The spec's reader: the shared checks (file, line and key in every message) and the values a
// spec holds.
class Reader : public logger::TomlChecker {
 public:
  using TomlChecker::TomlChecker;

  // A scalar as the command line writes it: integers and strings as they are, floats in
  // shortest round-trip form, booleans as true/false.
  std::string scalar_text(const toml::node& n, const std::string& where) const {
    if (auto v = n.value_exact<std::int64_t>()) return std::to_string(*v);
    if (auto v = n.value_exact<double>()) {
      if (std::isinf(*v)) return *v > 0 ? "inf" : "-inf";
      return format_double(*v);
    }
    if (auto v = n.value_exact<std::string>()) return *v;
    if (auto v = n.value_exact<bool>()) return *v ? "true" : "false";
    fail(&n, where, "expected a number, a string or a boolean");
  }

  // A string, or an array of strings as one list value (analysis::join_option_list: channel
  // lists as on the command line, a name holding ',' quoted).
  std::string list_text(const toml::node& n, const std::string& where) const {
    if (const auto* a = n.as_array()) {
      std::vector<std::string> items;
      for (const auto& item : *a) items.push_back(scalar_text(item, where));
      return an::join_option_list(items);
    }
    return scalar_text(n, where);
  }

  std::vector<std::string> strings(const toml::node& n, const std::string& where) const {
    std::vector<std::string> out;
    if (auto s = n.value_exact<std::string>()) return {*s};
    const auto* a = n.as_array();
    if (!a) fail(&n, where, "expected a string or an array of strings");
    for (const auto& item : *a) {
      auto s = item.value_exact<std::string>();
      if (!s) fail(&item, where, "expected strings");
      if (std::find(out.begin(), out.end(), *s) != out.end())
        fail(&item, where, "'" + *s + "' is listed twice");
      out.push_back(*s);
    }
    return out;
  }

  std::string text(const toml::node& n, const std::string& where) const {
    auto s = n.value_exact<std::string>();
    if (!s) fail(&n, where, "expected a string");
    return *s;
  }
};

// Checks one train option value the way `train` would, naming the spec line on failure.
void check_option(const Reader& r, const toml::node& n, const std::string& where,
                  const std::string& name, const std::string& value) {
  const auto& table = an::train_option_table();
  const bool known = std::any_of(table.begin(), table.end(),
                                 [&](const an::TrainOptionInfo& i) { return i.name == name; });
  if (!known) {
    std::string list;
    for (const auto& i : table) list += (list.empty() ? "" : ", ") + i.name;
    r.fail(&n, where, "'" + name + "' is not an option of anemone train (one of: " + list + ")");
  }
  if (name == "seed") r.fail(&n, where, "seeds come from [cv] seeds, not from a train option");
  try {
    an::resolve_train_options({{name, value}});
  } catch (const Error& e) {
    r.fail(&n, where, e.what());
  }
}

std::filesystem::path resolve(const std::filesystem::path& base, const std::string& p) {
  const std::filesystem::path path(p);
  return path.is_absolute() ? path : (base / path).lexically_normal();
}

// The [data] table: missions, imports (paths relative to `base_dir`), dataset options.
const toml::table& read_data(const Reader& r, const toml::table& root,
                             const std::filesystem::path& base_dir, SweepSpec& spec) {
  const auto* data = root.get_as<toml::table>("data");
  if (!data) r.fail(&root, "", "missing table [data] (missions, inputs, outputs, rate)");
  std::vector<std::string_view> keys = {"missions", "import"};
  keys.insert(keys.end(), kDatasetOptions.begin(), kDatasetOptions.end());
  r.known_keys(*data, "[data]", keys);
  for (auto&& [key, value] : *data) {
    const std::string k(key.str());
    const std::string where = "[data] " + k;
    if (k == "missions") {
      spec.missions = r.strings(value, where);
    } else if (k == "import") {
      const auto* list = value.as_array();
      if (!list) r.fail(&value, where, "expected [[data.import]] tables");
      for (const auto& item : *list) {
        const auto* t = item.as_table();
        if (!t) r.fail(&item, where, "expected [[data.import]] tables");
        r.known_keys(*t, "[[data.import]]", {"mission", "mapping", "dir"});
        ImportSpec imp;
        for (const char* required : {"mission", "mapping", "dir"}) {
          if (!t->get(required))
            r.fail(&item, "[[data.import]]", std::string("missing key '") + required + "'");
        }
        imp.mission = r.text(*t->get("mission"), "[[data.import]] mission");
        imp.mapping = resolve(base_dir, r.text(*t->get("mapping"), "[[data.import]] mapping"));
        imp.dir = resolve(base_dir, r.text(*t->get("dir"), "[[data.import]] dir"));
        spec.imports.push_back(imp);
      }
    } else {
      const std::string v = r.list_text(value, where);
      check_option(r, value, where, k, v);
      spec.fixed[k] = v;
    }
  }
  if (spec.missions.empty()) r.fail(data, "[data]", "missing key 'missions' (mission names)");

  return *data;
}

// The [train] table: options every trial shares.
void read_train(const Reader& r, const toml::node* n, SweepSpec& spec) {
  const auto* train = n->as_table();
  if (!train) r.fail(n, "train", "expected a table [train]");
  for (auto&& [key, value] : *train) {
    const std::string k(key.str());
    const std::string where = "[train] " + k;
    if (is_dataset_option(k)) r.fail(&value, where, "a dataset option: give it in [data]");
    const std::string v = r.list_text(value, where);
    check_option(r, value, where, k, v);
    spec.fixed[k] = v;
  }
}

// The [grid] table: the axes in the file's order, values compared as train reads them.
void read_grid(const Reader& r, const toml::node* n, SweepSpec& spec) {
  const auto* grid = n->as_table();
  if (!grid) r.fail(n, "grid", "expected a table [grid]");
  // toml++ iterates keys sorted; the file's order is the order of their source lines.
  std::vector<std::pair<const toml::key*, const toml::node*>> keys;
  for (auto&& [key, value] : *grid) keys.push_back({&key, &value});
  std::sort(keys.begin(), keys.end(), [](const auto& a, const auto& b) {
    return a.second->source().begin < b.second->source().begin;
  });
  for (const auto& [key, value] : keys) {
    const std::string k(key->str());
    const std::string where = "[grid] " + k;
    if (is_dataset_option(k)) {
      r.fail(value, where, "a dataset option cannot vary within a sweep: give it in [data]");
    }
    if (spec.fixed.contains(k)) r.fail(value, where, "also given in [data] or [train]");
    const auto* values = value->as_array();
    if (!values || values->empty()) r.fail(value, where, "expected a non-empty array of values");
    GridAxis axis{k, {}};
    // Values compared as train reads them (canonical text: "8, 4" is "8,4", "1e-3" is
    // "0.001"): two spellings of one value would plan the same trials twice.
    std::vector<std::string> canonical;
    for (const auto& item : *values) {
      const std::string v = r.scalar_text(item, where);
      check_option(r, item, where, k, v);
      const std::string c = an::resolve_train_options({{k, v}}).at(k);
      const auto same = std::find(canonical.begin(), canonical.end(), c);
      if (same != canonical.end()) {
        const std::string& first = axis.values[static_cast<std::size_t>(same - canonical.begin())];
        std::string what = "the value '" + v + "' is ";
        if (first != v) what.append("the value '").append(first).append("' ");
        what += "listed twice";
        if (first != v) what.append(" (train reads both as ").append(c).append(")");
        r.fail(&item, where, what);
      }
      axis.values.push_back(v);
      canonical.push_back(c);
    }
    spec.grid.push_back(axis);
  }
}

// The [cv] table: scheme, folds, seeds, per_mission, train and test missions.
void read_cv(const Reader& r, const toml::node* n, SweepSpec& spec) {
  const auto* cv = n->as_table();
  if (!cv) r.fail(n, "cv", "expected a table [cv]");
  r.known_keys(*cv, "[cv]", {"scheme", "folds", "seeds", "per_mission", "train", "test"});
  if (const auto* s = cv->get("scheme")) {
    const std::string scheme = r.text(*s, "[cv] scheme");
    if (scheme == "blocked_kfold") {
      spec.scheme = CvScheme::BlockedKFold;
    } else if (scheme == "leave_one_mission_out") {
      spec.scheme = CvScheme::LeaveOneMissionOut;
    } else if (scheme == "train_test") {
      spec.scheme = CvScheme::TrainTest;
    } else {
      r.fail(s, "[cv] scheme",
             "expected blocked_kfold, leave_one_mission_out or train_test, got '" + scheme + "'");
    }
  }
  if (const auto* f = cv->get("folds")) {
    auto v = f->value_exact<std::int64_t>();
    if (!v || *v < 2 || *v > 100) r.fail(f, "[cv] folds", "expected an integer from 2 to 100");
    spec.folds = static_cast<int>(*v);
  }
  if (const auto* s = cv->get("seeds")) {
    const auto* a = s->as_array();
    if (!a || a->empty()) r.fail(s, "[cv] seeds", "expected a non-empty array of integers");
    spec.seeds.clear();
    for (const auto& item : *a) {
      auto v = item.value_exact<std::int64_t>();
      if (!v || *v < 0) r.fail(&item, "[cv] seeds", "expected integers >= 0");
      if (std::find(spec.seeds.begin(), spec.seeds.end(), *v) != spec.seeds.end())
        r.fail(&item, "[cv] seeds", "seed " + std::to_string(*v) + " is listed twice");
      spec.seeds.push_back(static_cast<std::uint64_t>(*v));
    }
  }
  if (const auto* p = cv->get("per_mission")) {
    auto v = p->value_exact<bool>();
    if (!v) r.fail(p, "[cv] per_mission", "expected true or false");
    spec.per_mission = *v;
  }
  if (const auto* t = cv->get("train")) spec.train_missions = r.strings(*t, "[cv] train");
  if (const auto* t = cv->get("test")) spec.test_missions = r.strings(*t, "[cv] test");
  auto listed = [&](const std::vector<std::string>& names, const char* where) {
    for (const auto& m : names) {
      if (std::find(spec.missions.begin(), spec.missions.end(), m) == spec.missions.end())
        r.fail(cv, where, "mission '" + m + "' is not in [data] missions");
    }
  };
  if (spec.scheme == CvScheme::TrainTest) {
    if (spec.train_missions.empty() || spec.test_missions.empty())
      r.fail(cv, "[cv]", "scheme train_test needs train = [...] and test = [...]");
    listed(spec.train_missions, "[cv] train");
    listed(spec.test_missions, "[cv] test");
  } else if (!spec.train_missions.empty() || !spec.test_missions.empty()) {
    r.fail(cv, "[cv]", "train and test belong to scheme train_test");
  }
  if (spec.scheme == CvScheme::LeaveOneMissionOut && spec.missions.size() < 2)
    r.fail(cv, "[cv]", "leave_one_mission_out needs at least two missions");
  if (spec.per_mission && spec.scheme != CvScheme::BlockedKFold)
    r.fail(cv, "[cv] per_mission", "per_mission applies to blocked_kfold");
}

// The [eval] table: horizons, warm-up, predictor and its past.
void read_eval(const Reader& r, const toml::node* n, SweepSpec& spec) {
  const auto* eval = n->as_table();
  if (!eval) r.fail(n, "eval", "expected a table [eval]");
  r.known_keys(*eval, "[eval]", {"horizons", "warmup", "predictor", "past"});
  if (const auto* h = eval->get("horizons")) {
    const auto* a = h->as_array();
    if (!a || a->empty()) r.fail(h, "[eval] horizons", "expected a non-empty array");
    spec.horizons.clear();
    for (const auto& item : *a) {
      double value = 0;
      try {
        value = an::parse_horizon(r.scalar_text(item, "[eval] horizons"));
      } catch (const Error& e) {
        r.fail(&item, "[eval] horizons", e.what());
      }
      const std::string canonical = horizon_text(value);
      if (std::find(spec.horizons.begin(), spec.horizons.end(), canonical) != spec.horizons.end())
        r.fail(&item, "[eval] horizons", "horizon " + canonical + " is listed twice");
      spec.horizons.push_back(canonical);
    }
  }
  if (const auto* w = eval->get("warmup")) {
    auto v = w->value<double>();
    if (!v || !(*v >= 0) || !std::isfinite(*v))
      r.fail(w, "[eval] warmup", "expected a number of seconds >= 0");
    spec.warmup_s = *v;
  }
  if (const auto* p = eval->get("predictor")) {
    try {
      spec.predictor = an::parse_predictor(r.scalar_text(*p, "[eval] predictor"));
    } catch (const Error& e) {
      r.fail(p, "[eval] predictor", e.what());
    }
  }
  if (const auto* w = eval->get("past")) {
    auto v = w->value<double>();
    if (!v || !(*v >= 0) || !std::isfinite(*v))
      r.fail(w, "[eval] past", "expected a number of seconds >= 0");
    if (spec.predictor == an::Predictor::Anchor)
      r.fail(w, "[eval] past", "applies to predictor = \"disturbance\" or \"input-disturbance\"");
    spec.past_s = *v;
  }
  if (spec.predictor != an::Predictor::Anchor) {
    for (const auto& h : spec.horizons) {
      if (h == "inf")
        r.fail(n, "[eval] predictor",
               an::to_string(spec.predictor) + " predicts windows: every horizon finite");
    }
  }
}

// The [report] table's rank_by (metric, horizon); its horizon defaults to the first.
void read_report(const Reader& r, const toml::node* n, SweepSpec& spec) {
  const auto* report = n->as_table();
  if (!report) r.fail(n, "report", "expected a table [report]");
  r.known_keys(*report, "[report]", {"rank_by"});
  if (const auto* rb = report->get("rank_by")) {
    const auto* t = rb->as_table();
    if (!t) r.fail(rb, "[report] rank_by", "expected { metric = \"nrmse\", horizon = 5 }");
    r.known_keys(*t, "[report] rank_by", {"metric", "horizon"});
    if (const auto* m = t->get("metric")) {
      spec.rank_by.metric = r.text(*m, "[report] rank_by metric");
      const std::vector<std::string> metrics = {"rmse", "nrmse", "fit_pct", "max_abs"};
      if (std::find(metrics.begin(), metrics.end(), spec.rank_by.metric) == metrics.end())
        r.fail(m, "[report] rank_by metric", "expected rmse, nrmse, fit_pct or max_abs");
    }
    if (const auto* h = t->get("horizon")) {
      double value = 0;
      try {
        value = an::parse_horizon(r.scalar_text(*h, "[report] rank_by horizon"));
      } catch (const Error& e) {
        r.fail(h, "[report] rank_by horizon", e.what());
      }
      spec.rank_by.horizon = horizon_text(value);
      if (std::find(spec.horizons.begin(), spec.horizons.end(), spec.rank_by.horizon) ==
          spec.horizons.end())
        r.fail(h, "[report] rank_by horizon", "not one of [eval] horizons");
    }
  }
}

// The [retrain] table: the parent sweep and the configurations retrained.
void read_retrain(const Reader& r, const toml::node* n, SweepSpec& spec) {
  const auto* retrain = n->as_table();
  if (!retrain) r.fail(n, "retrain", "expected a table [retrain]");
  r.known_keys(*retrain, "[retrain]", {"parent", "configurations"});
  const auto* parent = retrain->get("parent");
  if (!parent) r.fail(n, "[retrain]", "missing key 'parent' (the id of the sweep retrained)");
  spec.retrain_parent = r.text(*parent, "[retrain] parent");
  const auto* list = retrain->get("configurations");
  const auto* a = list ? list->as_array() : nullptr;
  if (!a || a->empty())
    r.fail(list ? list : n, "[retrain] configurations", "expected a non-empty array of integers");
  const auto total = static_cast<std::int64_t>(spec.grid_configurations().size());
  for (const auto& item : *a) {
    auto v = item.value_exact<std::int64_t>();
    if (!v || *v < 1 || *v > total) {
      r.fail(&item, "[retrain] configurations",
             "expected configuration numbers from 1 to " + std::to_string(total));
    }
    if (std::find(spec.retrain_configurations.begin(), spec.retrain_configurations.end(), *v) !=
        spec.retrain_configurations.end())
      r.fail(&item, "[retrain] configurations", std::to_string(*v) + " is listed twice");
    spec.retrain_configurations.push_back(static_cast<int>(*v));
  }
}

// What train would refuse, named by its spec line before any mission is synchronized: the trial
// count, each [data] and [train] value alone, them together, each grid value beside them, and
// options that exclude each other.
void check_trainable(const Reader& r, const toml::table& root, const toml::table& data_table,
                     const std::string& name, const SweepSpec& spec) {
  const toml::table* data = &data_table;
  // The trials: configurations x seeds x folds (counted in floating point: a grid can overflow).
  double trials = static_cast<double>(spec.seeds.size());
  for (const auto& axis : spec.grid) trials *= static_cast<double>(axis.values.size());
  if (spec.scheme == CvScheme::BlockedKFold) {
    trials *= spec.folds * (spec.per_mission ? static_cast<double>(spec.missions.size()) : 1.0);
  } else if (spec.scheme == CvScheme::LeaveOneMissionOut) {
    trials *= static_cast<double>(spec.missions.size());
  }
  if (trials > static_cast<double>(kMaxSweepTrials)) {
    r.fail(root.get("grid"), "[grid]",
           "the sweep would have " + format_double(trials) + " trials, more than " +
               std::to_string(kMaxSweepTrials) +
               " (each is a training): split the grid into several sweeps");
  }
  // Values train would refuse (a rate of 0, epochs 0, P = -1, lr < 0) fail now, naming their
  // line, not after the missions are synchronized: [data] and [train] together, then each grid
  // value beside them.
  auto refused = [&](const an::TrainOptionValues& config) -> std::string {
    try {
      an::TrainJob job = an::make_train_job(config);
      job.options.validate();
      if (!(job.dataset.rate_hz > 0)) return "the grid rate must be > 0 Hz";
    } catch (const Error& e) {
      return e.what();
    }
    return {};
  };
  if (!data->get("rate")) r.fail(data, "[data]", "missing key 'rate' (the grid rate in Hz)");
  // Each [data] and [train] value alone (beside a valid rate), to name its line.
  for (const toml::table* table :
       std::initializer_list<const toml::table*>{data, root.get_as<toml::table>("train")}) {
    if (!table) continue;
    for (auto&& [key, value] : *table) {
      const std::string k(key.str());
      if (!spec.fixed.contains(k)) continue;  // missions, import
      an::TrainOptionValues alone = {{"rate", "1"}};
      alone[k] = spec.fixed.at(k);
      if (const std::string why = refused(alone); !why.empty())
        r.fail(&value, (table == data ? "[data] " : "[train] ") + k, why);
    }
  }
  // Together (each value alone passed above: a conflict between them).
  if (const std::string why = refused(spec.fixed); !why.empty())
    r.fail(root.get("train") ? root.get("train") : data, "[data] and [train]", why);
  if (const auto* g = root.get_as<toml::table>("grid")) {
    for (const auto& axis : spec.grid) {
      const auto* values = g->get(axis.option)->as_array();
      for (std::size_t i = 0; i < axis.values.size(); ++i) {
        an::TrainOptionValues config = spec.fixed;
        config[axis.option] = axis.values[i];
        if (const std::string why = refused(config); !why.empty())
          r.fail(values->get(i), "[grid] " + axis.option, why);
      }
    }
  }
  // Options that exclude each other (layers with hidden, ...) fail now, not trial by trial.
  for (const auto& config : spec.configurations()) {
    try {
      an::resolve_train_options(config);
    } catch (const Error& e) {
      throw Error(name + ": " + e.what());
    }
  }
}

}  // namespace

std::string_view to_string(CvScheme scheme) {
  switch (scheme) {
    case CvScheme::BlockedKFold:
      return "blocked_kfold";
    case CvScheme::LeaveOneMissionOut:
      return "leave_one_mission_out";
    case CvScheme::TrainTest:
      return "train_test";
  }
  return "?";
}

bool is_dataset_option(std::string_view name) {
  return std::find(kDatasetOptions.begin(), kDatasetOptions.end(), name) != kDatasetOptions.end();
}

std::string horizon_text(double horizon_s) {
  return std::isinf(horizon_s) ? "inf" : format_double(horizon_s);
}

SweepSpec load_sweep_spec(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open the sweep spec");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::filesystem::path base =
      path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  SweepSpec spec = parse_sweep_spec(buffer.str(), path.string(), base);
  spec.path = path;
  return spec;
}

SweepSpec parse_sweep_spec(const std::string& text, const std::string& name,
                           const std::filesystem::path& base_dir) {
  Reader r(name);
  toml::table root;
  try {
    root = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    throw Error(name + ": line " + std::to_string(e.source().begin.line) + ": " +
                std::string(e.description()));
  }
  SweepSpec spec;
  spec.text = text;
  r.known_keys(root, "", {"name", "data", "train", "grid", "cv", "eval", "report", "retrain"});
  if (const auto* n = root.get("name")) {
    spec.name = r.text(*n, "name");
    if (spec.name.empty()) r.fail(n, "name", "must not be empty");
  }
  if (spec.name.empty()) r.fail(&root, "", "missing key 'name' (the sweep's name, a string)");
  const toml::table& data = read_data(r, root, base_dir, spec);
  if (const auto* n = root.get("train")) read_train(r, n, spec);
  if (const auto* n = root.get("grid")) read_grid(r, n, spec);
  if (const auto* n = root.get("cv")) read_cv(r, n, spec);
  if (const auto* n = root.get("eval")) read_eval(r, n, spec);
  spec.rank_by.horizon = spec.horizons.front();
  if (const auto* n = root.get("report")) read_report(r, n, spec);
  if (const auto* n = root.get("retrain")) read_retrain(r, n, spec);
  check_trainable(r, root, data, name, spec);
  return spec;
}

nlohmann::json SweepSpec::canonical() const {
  nlohmann::json grid_json = nlohmann::json::array();
  for (const auto& axis : grid)
    grid_json.push_back({{"option", axis.option}, {"values", axis.values}});
  nlohmann::json imports_json = nlohmann::json::array();
  for (const auto& i : imports) imports_json.push_back({{"mission", i.mission}});
  nlohmann::json j = {{"name", name},
                      {"missions", missions},
                      {"imports", imports_json},
                      {"fixed", an::resolve_train_options(fixed)},
                      {"grid", grid_json},
                      {"cv",
                       {{"scheme", to_string(scheme)},
                        {"folds", folds},
                        {"seeds", seeds},
                        {"per_mission", per_mission},
                        {"train", train_missions},
                        {"test", test_missions}}},
                      {"eval",
                       {{"horizons", horizons},
                        {"warmup_s", warmup_s ? nlohmann::json(*warmup_s) : nlohmann::json()}}},
                      {"report", {{"metric", rank_by.metric}, {"horizon", rank_by.horizon}}}};
  // Only a sweep with a disturbance predictor has its keys, so that every other keeps its id.
  if (predictor != an::Predictor::Anchor) {
    j["eval"]["predictor"] = an::to_string(predictor);
    j["eval"]["past_s"] = past_s;
  }
  // Only a retrain sweep has the key, so that every other sweep keeps its id.
  if (!retrain_parent.empty()) {
    j["retrain"] = {{"parent", retrain_parent}, {"configurations", retrain_configurations}};
  }
  return j;
}

std::vector<an::TrainOptionValues> SweepSpec::configurations() const {
  std::vector<an::TrainOptionValues> all = grid_configurations();
  if (retrain_configurations.empty()) return all;
  std::vector<an::TrainOptionValues> chosen;
  for (int c : retrain_configurations) chosen.push_back(all.at(static_cast<std::size_t>(c - 1)));
  return chosen;
}

std::vector<an::TrainOptionValues> SweepSpec::grid_configurations() const {
  std::vector<an::TrainOptionValues> out = {fixed};
  for (const auto& axis : grid) {
    std::vector<an::TrainOptionValues> next;
    for (const auto& base : out) {
      for (const auto& value : axis.values) {
        auto c = base;
        c[axis.option] = value;
        next.push_back(std::move(c));
      }
    }
    out = std::move(next);
  }
  return out;
}

}  // namespace anemone::sweeps
