#include "anemone/sweeps/merge.hpp"

#include <functional>
#include <map>
#include <optional>
#include <set>

#include "anemone/analysis/model_file.hpp"
#include "anemone/schema/clock.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/sweeps/store.hpp"

namespace anemone::sweeps {
namespace {

namespace an = anemone::analysis;

std::string blob_text(const schema::Statement& s, int column) {
  auto b = s.column_blob(column);
  return {reinterpret_cast<const char*>(b.data()), b.size()};
}

std::span<const std::byte> bytes_of(const std::string& s) {
  return {reinterpret_cast<const std::byte*>(s.data()), s.size()};
}

struct OtherSweep {
  std::string id, name, spec_path, spec_text, spec_json, datasets, folds, kernels, created_at,
      finished_at, parent;
  SweepState state = SweepState::Active;
};

// A trial row of the other database, every column as stored.
struct OtherTrial {
  std::string key, configuration, fold, train_command, kernels, reason, result, curve, started_at,
      finished_at;
  TrialState state = TrialState::Pending;
  std::int64_t seed = 0, attempts = 0, ordinal = 0, fold_index = 0;
  double seconds = 0.0, cost = 0.0;
  bool has_reason = false, has_result = false, has_curve = false, has_model = false,
       has_checkpoint = false, has_seconds = false, has_finished_at = false, has_started_at = false;
  std::string model, checkpoint;
  bool finished() const { return state == TrialState::Done || state == TrialState::Failed; }
};

std::string short_hash(const std::string& h) { return h.substr(0, 12); }

// Why the stored model of `t` cannot belong to a sweep over `datasets`, or "" when it can.
std::string model_mismatch(const OtherTrial& t, const nlohmann::json& datasets) {
  if (t.state != TrialState::Done) return "";
  an::ModelFile model;
  try {
    model = an::model_file_from_bytes(t.model, "trial " + short_hash(t.key));
  } catch (const std::exception& e) {
    return e.what();
  }
  const auto fold = nlohmann::json::parse(t.fold);
  std::vector<std::string> expected;
  for (const auto& m : fold.at("train_missions")) {
    expected.push_back(datasets.value(m.get<std::string>(), std::string()));
  }
  const auto trained_on = model.info.value("datasets", std::vector<std::string>{});
  if (trained_on != expected) {
    std::string there, here;
    for (const auto& h : trained_on) there += (there.empty() ? "" : ", ") + short_hash(h);
    for (const auto& h : expected) here += (here.empty() ? "" : ", ") + short_hash(h);
    return "trial " + short_hash(t.key) + " was trained on dataset(s) " + there +
           " and the sweep's are " + here;
  }
  return "";
}

// The other database's sweeps, oldest first.
std::vector<OtherSweep> read_sweeps(schema::Database& other, int version) {
  std::vector<OtherSweep> sweeps;
  auto s = other.prepare(
      std::string("SELECT id, name, spec_path, spec_text, spec_json, datasets, folds, kernels, "
                  "state, created_at, coalesce(finished_at, ''), ") +
      (version >= 3 ? "coalesce(parent, '')" : "''") + " FROM sweeps ORDER BY created_at, rowid");
  while (s.step()) {
    OtherSweep o;
    o.id = s.column_text(0);
    o.name = s.column_text(1);
    o.spec_path = s.column_text(2);
    o.spec_text = s.column_text(3);
    o.spec_json = s.column_text(4);
    o.datasets = s.column_text(5);
    o.folds = s.column_text(6);
    o.kernels = s.column_text(7);
    o.state = parse_sweep_state(s.column_text(8));
    o.created_at = s.column_text(9);
    o.finished_at = s.column_text(10);
    o.parent = s.column_text(11);
    sweeps.push_back(std::move(o));
  }
  return sweeps;
}

// The sweep here with `o`'s id: its kernel build (nothing when it is new here); and in
// `refuse_all` why none of its trials can merge (the same spec here over other datasets).
std::optional<std::string> sweep_here(schema::Database& into, const OtherSweep& o,
                                      std::string& refuse_all) {
  std::optional<std::string> kernels_here;
  {
    auto s = into.prepare("SELECT kernels FROM sweeps WHERE id = ?");
    s.bind(1, o.id);
    if (s.step()) kernels_here = s.column_text(0);
  }
  if (!kernels_here) {
    auto s = into.prepare("SELECT id, datasets FROM sweeps WHERE spec_json = ? AND id != ?");
    s.bind(1, o.spec_json).bind(2, o.id);
    if (s.step()) {
      const auto here = nlohmann::json::parse(s.column_text(1));
      const auto there = nlohmann::json::parse(o.datasets);
      std::string diff;
      for (const auto& [mission, hash] : there.items()) {
        const std::string h = here.value(mission, std::string("none"));
        if (h != hash.get<std::string>()) {
          diff += (diff.empty() ? "" : "; ") + std::string("mission ") + mission + " is dataset " +
                  short_hash(hash.get<std::string>()) + " there and " + short_hash(h) + " here";
        }
      }
      refuse_all = "the same spec as sweep " + s.column_text(0) + " here over other data (" + diff +
                   "): its trials are not comparable";
    }
  }
  return kernels_here;
}

// The trials of sweep `o` in the other database, in the sweep's order.
std::vector<OtherTrial> read_trials(schema::Database& other, const OtherSweep& o) {
  std::vector<OtherTrial> trials;
  auto s = other.prepare(
      "SELECT t.key, t.configuration, t.fold, t.seed, t.train_command, t.kernels, t.state, "
      "t.reason, t.attempts, t.result, t.curve, t.model, t.checkpoint, t.seconds, "
      "t.started_at, t.finished_at, st.ordinal, st.fold_index, st.cost "
      "FROM sweep_trials st JOIN trials t ON t.key = st.trial_key WHERE st.sweep_id = ? "
      "ORDER BY st.ordinal");
  s.bind(1, o.id);
  while (s.step()) {
    OtherTrial t;
    t.key = s.column_text(0);
    t.configuration = s.column_text(1);
    t.fold = s.column_text(2);
    t.seed = s.column_int(3);
    t.train_command = s.column_text(4);
    t.kernels = s.column_text(5);
    t.state = parse_trial_state(s.column_text(6));
    t.has_reason = !s.is_null(7);
    if (t.has_reason) t.reason = s.column_text(7);
    t.attempts = s.column_int(8);
    t.has_result = !s.is_null(9);
    if (t.has_result) t.result = s.column_text(9);
    t.has_curve = !s.is_null(10);
    if (t.has_curve) t.curve = s.column_text(10);
    t.has_model = !s.is_null(11);
    if (t.has_model) t.model = blob_text(s, 11);
    t.has_checkpoint = !s.is_null(12);
    if (t.has_checkpoint) t.checkpoint = blob_text(s, 12);
    t.has_seconds = !s.is_null(13);
    if (t.has_seconds) t.seconds = s.column_double(13);
    t.has_started_at = !s.is_null(14);
    if (t.has_started_at) t.started_at = s.column_text(14);
    t.has_finished_at = !s.is_null(15);
    if (t.has_finished_at) t.finished_at = s.column_text(15);
    t.ordinal = s.column_int(16);
    t.fold_index = s.column_int(17);
    t.cost = s.column_double(18);
    trials.push_back(std::move(t));
  }
  return trials;
}

// `o` as a new sweep here (active unless it finished there).
void insert_sweep(schema::Database& into, const OtherSweep& o) {
  auto s = into.prepare(
      "INSERT INTO sweeps (id, name, spec_path, spec_text, spec_json, datasets, folds, "
      "kernels, state, created_at, finished_at, parent) "
      "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, nullif(?, ''), nullif(?, ''))");
  s.bind(1, o.id)
      .bind(2, o.name)
      .bind(3, o.spec_path)
      .bind(4, o.spec_text)
      .bind(5, o.spec_json)
      .bind(6, o.datasets)
      .bind(7, o.folds)
      .bind(8, o.kernels)
      .bind(9,
            to_string(o.state == SweepState::Finished ? SweepState::Finished : SweepState::Active))
      .bind(10, o.created_at)
      .bind(11, o.state == SweepState::Finished ? o.finished_at : std::string())
      .bind(12, o.parent);
  s.run();
}

// Each trial of `o`: a finished one there that is not finished here is copied (unless its kernel
// build or model differ: refused), an unfinished one unknown here becomes pending with its
// checkpoint, the rest is skipped; every one is linked to the sweep here.
void merge_trials(schema::Database& into, const OtherSweep& o,
                  const std::vector<OtherTrial>& trials, const std::string& kernels,
                  const nlohmann::json& datasets, MergedSweep& m,
                  const std::function<void(const std::string&)>& refuse) {
  auto state_here = into.prepare("SELECT state FROM trials WHERE key = ?");
  auto link = into.prepare(
      "INSERT OR IGNORE INTO sweep_trials (sweep_id, ordinal, trial_key, fold_index, cost) "
      "VALUES (?, ?, ?, ?, ?)");
  auto insert_pending = into.prepare(
      "INSERT INTO trials (key, configuration, fold, seed, train_command, checkpoint) "
      "VALUES (?, ?, ?, ?, ?, ?)");
  auto upsert = into.prepare(
      "INSERT INTO trials (key, configuration, fold, seed, train_command, kernels, state, "
      "reason, attempts, result, curve, model, seconds, started_at, finished_at) "
      "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15) "
      "ON CONFLICT (key) DO UPDATE SET kernels = ?6, state = ?7, reason = ?8, "
      "attempts = attempts + ?9, result = ?10, curve = ?11, model = ?12, checkpoint = NULL, "
      "seconds = ?13, started_at = ?14, finished_at = ?15, worker = NULL, host = NULL, "
      "pid = NULL, heartbeat_ns = NULL");
  for (const OtherTrial& t : trials) {
    state_here.reset();
    state_here.bind(1, t.key);
    const std::optional<TrialState> here =
        state_here.step() ? std::optional(parse_trial_state(state_here.column_text(0)))
                          : std::nullopt;
    state_here.reset();
    const bool finished_here = here && (*here == TrialState::Done || *here == TrialState::Failed);
    if (t.finished() && !finished_here) {
      if (t.kernels != kernels) {
        refuse("trials computed with the " + t.kernels + " kernel build; the sweep here holds " +
               kernels + " results (the builds round differently)");
        continue;
      }
      if (const std::string why = model_mismatch(t, datasets); !why.empty()) {
        refuse(why);
        continue;
      }
      upsert.reset();
      upsert.bind(1, t.key)
          .bind(2, t.configuration)
          .bind(3, t.fold)
          .bind(4, t.seed)
          .bind(5, t.train_command)
          .bind(6, t.kernels)
          .bind(7, to_string(t.state))
          .bind(8, t.has_reason ? std::optional<std::string>(t.reason) : std::nullopt)
          .bind(9, t.attempts)
          .bind(10, t.has_result ? std::optional<std::string>(t.result) : std::nullopt)
          .bind(11, t.has_curve ? std::optional<std::string>(t.curve) : std::nullopt);
      if (t.has_model) {
        upsert.bind_blob(12, bytes_of(t.model));
      } else {
        upsert.bind_null(12);
      }
      upsert.bind(13, t.has_seconds ? std::optional<double>(t.seconds) : std::nullopt)
          .bind(14, t.has_started_at ? std::optional<std::string>(t.started_at) : std::nullopt)
          .bind(15, t.has_finished_at ? std::optional<std::string>(t.finished_at) : std::nullopt);
      upsert.run();
      ++m.added;
    } else {
      if (!here) {  // unfinished there, unknown here: pending, with its checkpoint
        insert_pending.reset();
        insert_pending.bind(1, t.key)
            .bind(2, t.configuration)
            .bind(3, t.fold)
            .bind(4, t.seed)
            .bind(5, t.train_command);
        if (t.has_checkpoint) {
          insert_pending.bind_blob(6, bytes_of(t.checkpoint));
        } else {
          insert_pending.bind_null(6);
        }
        insert_pending.run();
      }
      ++m.skipped;
    }
    link.reset();
    link.bind(1, o.id).bind(2, t.ordinal).bind(3, t.key).bind(4, t.fold_index).bind(5, t.cost);
    link.run();
  }
}

// A sweep whose every trial has now ended is finished here too.
void finish_if_ended(schema::Database& into, const std::string& id) {
  auto left = into.prepare(
      "SELECT count(*) FROM sweep_trials st JOIN trials t ON t.key = st.trial_key "
      "WHERE st.sweep_id = ? AND t.state IN ('pending', 'running')");
  left.bind(1, id);
  left.step();
  if (left.column_int(0) == 0) {
    auto fin = into.prepare(
        "UPDATE sweeps SET state = 'finished', finished_at = ? WHERE id = ? AND state != "
        "'finished'");
    fin.bind(1, utc_now_iso8601()).bind(2, id);
    fin.run();
  }
}

}  // namespace

std::int64_t MergeSummary::added() const {
  std::int64_t n = 0;
  for (const auto& s : sweeps) n += s.added;
  return n;
}
std::int64_t MergeSummary::skipped() const {
  std::int64_t n = 0;
  for (const auto& s : sweeps) n += s.skipped;
  return n;
}
std::int64_t MergeSummary::refused() const {
  std::int64_t n = 0;
  for (const auto& s : sweeps) n += s.refused;
  return n;
}

nlohmann::json MergeSummary::to_json() const {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& s : sweeps) {
    list.push_back({{"sweep_id", s.id},
                    {"name", s.name},
                    {"new", s.new_here},
                    {"added", s.added},
                    {"skipped", s.skipped},
                    {"refused", s.refused},
                    {"reasons", s.reasons}});
  }
  return {{"source", source},
          {"added", added()},
          {"skipped", skipped()},
          {"refused", refused()},
          {"sweeps", list}};
}

MergeSummary merge_database(schema::Database& into, const std::filesystem::path& other_path) {
  std::error_code ec;
  if (std::filesystem::equivalent(into.path(), other_path, ec)) {
    throw Error(other_path.string() + " is this database: nothing to merge");
  }
  schema::OpenOptions ro;
  ro.create = false;
  ro.read_only = true;
  auto other = schema::Database::open(other_path, ro);
  const int version = other.schema_version();
  if (version < 2) {
    throw Error(other_path.string() + " holds no sweeps (schema version " +
                std::to_string(version) + ")");
  }
  MergeSummary summary;
  summary.source = other_path.string();
  const std::vector<OtherSweep> sweeps = read_sweeps(other, version);

  schema::Transaction tx(into);
  for (const OtherSweep& o : sweeps) {
    MergedSweep m;
    m.id = o.id;
    m.name = o.name;
    std::set<std::string> reasons;
    auto refuse = [&](const std::string& why) {
      ++m.refused;
      if (reasons.insert(why).second) m.reasons.push_back(why);
    };
    // The sweep here: the same id, or (refused) the same spec over other datasets.
    std::string refuse_all;
    const std::optional<std::string> kernels_here = sweep_here(into, o, refuse_all);
    const nlohmann::json datasets = nlohmann::json::parse(o.datasets);
    const std::string& kernels = kernels_here ? *kernels_here : o.kernels;
    const std::vector<OtherTrial> trials = read_trials(other, o);
    if (!refuse_all.empty()) {
      for (std::size_t i = 0; i < trials.size(); ++i) refuse(refuse_all);
      summary.sweeps.push_back(std::move(m));
      continue;
    }
    if (!kernels_here) {
      m.new_here = true;
      insert_sweep(into, o);
    }
    merge_trials(into, o, trials, kernels, datasets, m, refuse);
    finish_if_ended(into, o.id);
    summary.sweeps.push_back(std::move(m));
  }
  tx.commit();
  return summary;
}

}  // namespace anemone::sweeps
