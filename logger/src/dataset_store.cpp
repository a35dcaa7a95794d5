// Datasets in the database (tables `datasets` and `dataset_segments`, migration 001) and the
// Dataset accessors the analysis library uses.
//
// A dataset row holds the canonical settings (`config`, which also lists the channels and the
// origin, so that a loaded dataset needs nothing else) and the synchronizer's report; each
// segment is one row whose blob is samples x channels little-endian doubles, row-major.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>

#include <nlohmann/json.hpp>

#include "anemone/logger/dataset.hpp"
#include "anemone/schema/clock.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::logger {
namespace {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::int64_t grid_ns(std::int64_t origin, std::int64_t k, double rate) {
  return origin + std::llround(static_cast<double>(k) * 1e9 / rate);
}

nlohmann::json report_to_json(const SyncReport& r) {
  nlohmann::json streams = nlohmann::json::array();
  for (const auto& s : r.streams) {
    streams.push_back({{"stream", s.stream},
                       {"clock", std::string(to_string(s.clock))},
                       {"offset_s", s.offset_s},
                       {"offset_estimated", s.offset_estimated},
                       {"samples_used", s.samples_used},
                       {"samples_dropped", s.samples_dropped},
                       {"duplicates", s.duplicates},
                       {"out_of_order", s.out_of_order},
                       {"non_finite", s.non_finite},
                       {"first_s", s.first_s},
                       {"last_s", s.last_s},
                       {"notes", s.notes}});
  }
  nlohmann::json cuts = nlohmann::json::array();
  for (const auto& c : r.cuts) {
    cuts.push_back({{"start_s", c.start_s},
                    {"end_s", c.end_s},
                    {"stream", c.stream},
                    {"channels", c.channels}});
  }
  return {{"streams", streams},
          {"cuts", cuts},
          {"grid_points_total", r.grid_points_total},
          {"grid_points_kept", r.grid_points_kept},
          {"short_segment_points", r.short_segment_points},
          {"derivative_method", r.derivative_method},
          {"timeline", std::string(to_string(r.timeline))},
          {"timeline_note", r.timeline_note}};
}

SyncReport report_from_json(const nlohmann::json& j) {
  SyncReport r;
  for (const auto& s : j.value("streams", nlohmann::json::array())) {
    SyncReport::StreamUse u;
    u.stream = s.value("stream", "");
    u.clock = parse_clock(s.value("clock", "receive"));
    u.offset_s = s.value("offset_s", 0.0);
    u.offset_estimated = s.value("offset_estimated", false);
    u.samples_used = s.value("samples_used", std::int64_t{0});
    u.samples_dropped = s.value("samples_dropped", std::int64_t{0});
    u.duplicates = s.value("duplicates", std::int64_t{0});
    u.out_of_order = s.value("out_of_order", std::int64_t{0});
    u.non_finite = s.value("non_finite", std::int64_t{0});
    u.first_s = s.value("first_s", 0.0);
    u.last_s = s.value("last_s", 0.0);
    u.notes = s.value("notes", "");
    r.streams.push_back(std::move(u));
  }
  for (const auto& c : j.value("cuts", nlohmann::json::array())) {
    SyncReport::Cut cut{c.value("start_s", 0.0), c.value("end_s", 0.0), c.value("stream", ""), {}};
    const nlohmann::json channels = c.value("channels", nlohmann::json::array());
    if (channels.is_array()) {
      cut.channels = channels.get<std::vector<std::string>>();
    } else if (channels.is_string()) {
      // Reports stored before the names became a list joined them with commas.
      const std::string text = channels.get<std::string>();
      for (std::size_t start = 0; start < text.size();) {
        const std::size_t end = std::min(text.find(',', start), text.size());
        cut.channels.push_back(text.substr(start, end - start));
        start = end + 1;
      }
    }
    r.cuts.push_back(std::move(cut));
  }
  r.grid_points_total = j.value("grid_points_total", std::int64_t{0});
  r.grid_points_kept = j.value("grid_points_kept", std::int64_t{0});
  r.short_segment_points = j.value("short_segment_points", std::int64_t{0});
  r.derivative_method = j.value("derivative_method", "");
  r.timeline = parse_clock(j.value("timeline", "receive"));
  r.timeline_note = j.value("timeline_note", "");
  return r;
}

// Header fields of a dataset row; `with_data` also reads the segment values.
Dataset read_dataset(MissionStore& store, const MissionInfo& mission, schema::Statement& row,
                     bool with_data) {
  Dataset ds;
  ds.id = row.column_int(0);
  ds.mission = mission.meta.name;
  ds.hash = row.column_text(1);
  ds.rate_hz = row.column_double(2);
  ds.config_json = row.column_text(3);
  const std::string report_text = row.column_text(4);
  ds.created_at = row.column_text(5);
  nlohmann::json cfg;
  try {
    cfg = nlohmann::json::parse(ds.config_json);
    ds.report = report_from_json(nlohmann::json::parse(report_text));
    ds.origin_ns = cfg.at("origin_ns").get<std::int64_t>();
    for (const auto& c : cfg.at("channels")) {
      ds.channels.push_back({c.at("name").get<std::string>(), c.value("stream", ""),
                             parse_role(c.value("role", "state")), c.value("unit", ""),
                             c.value("angle", false), c.value("derived", false)});
    }
  } catch (const nlohmann::json::exception& e) {
    throw Error("dataset " + ds.hash + " of mission '" + mission.meta.name +
                "' has unreadable settings (" + e.what() + "); run `anemone check`");
  }
  const auto cols = static_cast<Eigen::Index>(ds.channels.size());
  auto seg =
      store.database().prepare(with_data ? "SELECT start_ns, samples, data FROM dataset_segments "
                                           "WHERE dataset_id = ? ORDER BY position"
                                         : "SELECT start_ns, samples FROM dataset_segments "
                                           "WHERE dataset_id = ? ORDER BY position");
  seg.bind(1, ds.id);
  while (seg.step()) {
    Segment s;
    const std::int64_t k =
        std::llround(static_cast<double>(seg.column_int(0) - ds.origin_ns) * ds.rate_hz / 1e9);
    s.start_s = static_cast<double>(k) / ds.rate_hz;
    const std::int64_t rows = seg.column_int(1);
    if (!with_data) {
      s.data.resize(rows, 0);
    } else {
      auto blob = seg.column_blob(2);
      if (blob.size() != static_cast<std::size_t>(rows * cols) * sizeof(double)) {
        throw Error("dataset " + ds.hash + " has a corrupt segment (" +
                    std::to_string(blob.size()) + " bytes for " + std::to_string(rows) + " x " +
                    std::to_string(cols) + " values); run `anemone check`");
      }
      RowMajor m(rows, cols);
      if (blob.size()) std::memcpy(m.data(), blob.data(), blob.size());
      s.data = m;
    }
    ds.segments.push_back(std::move(s));
  }
  return ds;
}

constexpr const char* kDatasetColumns = "id, hash, rate_hz, config, report, created_at";

// The id of the one dataset whose hash starts with `prefix`.
std::int64_t resolve(MissionStore& store, const MissionInfo& mission, const std::string& prefix) {
  auto& db = store.database();
  if (prefix.empty()) {
    auto s = db.prepare("SELECT id FROM datasets WHERE mission_id = ? ORDER BY id DESC LIMIT 1");
    s.bind(1, mission.id);
    if (!s.step()) {
      throw Error("mission '" + mission.meta.name +
                  "' has no dataset (run `anemone sync --mission " + mission.meta.name +
                  " --rate HZ` first)");
    }
    return s.column_int(0);
  }
  for (char c : prefix) {
    if (!std::isxdigit(static_cast<unsigned char>(c))) {
      throw Error("a dataset hash is hexadecimal, got '" + prefix + "'");
    }
  }
  auto s = db.prepare(
      "SELECT id, hash FROM datasets WHERE mission_id = ? AND substr(hash, 1, ?) = lower(?) "
      "ORDER BY id");
  s.bind(1, mission.id).bind(2, static_cast<std::int64_t>(prefix.size())).bind(3, prefix);
  std::vector<std::pair<std::int64_t, std::string>> found;
  while (s.step()) found.push_back({s.column_int(0), s.column_text(1)});
  if (found.empty()) {
    throw Error("mission '" + mission.meta.name + "' has no dataset '" + prefix +
                "' (`anemone datasets --mission " + mission.meta.name + "` lists them)");
  }
  if (found.size() > 1) {
    std::string names;
    for (const auto& f : found) names += (names.empty() ? "" : ", ") + f.second.substr(0, 16);
    throw Error("dataset prefix '" + prefix + "' is ambiguous (" + names + ")");
  }
  return found[0].first;
}

}  // namespace

// ---- Dataset accessors -----------------------------------------------------------------------

std::int64_t Dataset::samples() const {
  std::int64_t n = 0;
  for (const auto& s : segments) n += s.samples();
  return n;
}

std::size_t Dataset::channel_index(const std::string& name) const {
  for (std::size_t i = 0; i < channels.size(); ++i) {
    if (channels[i].name == name) return i;
  }
  std::string names;
  for (const auto& c : channels) names += (names.empty() ? "" : ", ") + c.name;
  throw Error("dataset " + hash.substr(0, 12) + " has no channel '" + name +
              "' (channels: " + names + ")");
}

Eigen::MatrixXd Dataset::columns(const Segment& segment,
                                 const std::vector<std::string>& names) const {
  Eigen::MatrixXd out(segment.data.rows(), static_cast<Eigen::Index>(names.size()));
  for (std::size_t j = 0; j < names.size(); ++j) {
    const auto c = static_cast<Eigen::Index>(channel_index(names[j]));
    if (c >= segment.data.cols()) {
      throw Error("dataset " + hash.substr(0, 12) + " was listed without its values; load it");
    }
    out.col(static_cast<Eigen::Index>(j)) = segment.data.col(c);
  }
  return out;
}

std::int64_t Dataset::grid_index(const Segment& segment) const {
  return std::llround(segment.start_s * rate_hz);
}

double Dataset::time_s(const Segment& segment, std::int64_t row) const {
  return grid_time_s(segment.start_s, rate_hz, row);
}

// ---- storage ---------------------------------------------------------------------------------

void save_dataset(MissionStore& store, const MissionInfo& mission, Dataset& dataset) {
  auto& db = store.database();
  schema::Transaction tx(db);
  // The mission read at the start may have been deleted since (a long sync), and its id given to
  // a new mission: the dataset would then be another mission's. Its creation time tells.
  auto same = db.prepare("SELECT created_at FROM missions WHERE id = ?");
  same.bind(1, mission.id);
  if (!same.step() || same.column_text(0) != mission.created_at) {
    throw Error("mission '" + mission.meta.name +
                "' was deleted while its dataset was computed: nothing stored");
  }
  auto existing =
      db.prepare("SELECT id, created_at FROM datasets WHERE mission_id = ? AND hash = ?");
  existing.bind(1, mission.id).bind(2, dataset.hash);
  if (existing.step()) {
    // Same settings and same samples: stored once.
    dataset.id = existing.column_int(0);
    dataset.created_at = existing.column_text(1);
    return;
  }
  dataset.created_at = utc_now_iso8601();
  auto ins = db.prepare(
      "INSERT INTO datasets (mission_id, hash, rate_hz, config, report, samples, created_at) "
      "VALUES (?, ?, ?, ?, ?, ?, ?)");
  ins.bind(1, mission.id).bind(2, dataset.hash).bind(3, dataset.rate_hz);
  ins.bind(4, dataset.config_json).bind(5, report_to_json(dataset.report).dump());
  ins.bind(6, dataset.samples()).bind(7, dataset.created_at);
  ins.run();
  dataset.id = db.last_insert_rowid();
  auto seg = db.prepare(
      "INSERT INTO dataset_segments (dataset_id, position, start_ns, samples, data) "
      "VALUES (?, ?, ?, ?, ?)");
  RowMajor buffer;
  for (std::size_t i = 0; i < dataset.segments.size(); ++i) {
    const Segment& s = dataset.segments[i];
    buffer = s.data;
    seg.bind(1, dataset.id).bind(2, static_cast<std::int64_t>(i));
    seg.bind(3, grid_ns(dataset.origin_ns, dataset.grid_index(s), dataset.rate_hz));
    seg.bind(4, s.samples());
    seg.bind_blob(5, std::as_bytes(std::span<const double>(
                         buffer.data(), static_cast<std::size_t>(buffer.size()))));
    seg.run();
    seg.reset();
  }
  tx.commit();
}

Dataset load_dataset(MissionStore& store, const MissionInfo& mission, const std::string& hash) {
  const std::int64_t id = resolve(store, mission, hash);
  auto s = store.database().prepare("SELECT " + std::string(kDatasetColumns) +
                                    " FROM datasets WHERE id = ?");
  s.bind(1, id);
  s.step();
  return read_dataset(store, mission, s, true);
}

std::vector<Dataset> list_datasets(MissionStore& store, const MissionInfo& mission) {
  auto s = store.database().prepare("SELECT " + std::string(kDatasetColumns) +
                                    " FROM datasets WHERE mission_id = ? ORDER BY id");
  s.bind(1, mission.id);
  std::vector<Dataset> out;
  while (s.step()) out.push_back(read_dataset(store, mission, s, false));
  return out;
}

std::optional<std::string> mission_holding_dataset(MissionStore& store, const std::string& hash,
                                                   std::string_view preferred) {
  auto s = store.database().prepare(
      "SELECT m.name FROM datasets d JOIN missions m ON m.id = d.mission_id WHERE d.hash = ? "
      "ORDER BY m.name = ? DESC, m.id LIMIT 1");
  s.bind(1, hash).bind(2, preferred);
  if (!s.step()) return std::nullopt;
  return s.column_text(0);
}

void delete_dataset(MissionStore& store, const MissionInfo& mission, const std::string& hash) {
  if (hash.empty()) throw Error("name the dataset to delete by its hash");
  schema::Transaction tx(store.database());
  const std::int64_t id = resolve(store, mission, hash);
  auto s = store.database().prepare("DELETE FROM datasets WHERE id = ?");
  s.bind(1, id).run();
  tx.commit();
}

std::string sync_report_json(const SyncReport& report) { return report_to_json(report).dump(); }

}  // namespace anemone::logger
