#include "anemone/logger/store.hpp"

#include <bit>
#include <cstring>

#include "anemone/schema/clock.hpp"

namespace anemone::logger {
namespace {

static_assert(std::endian::native == std::endian::little,
              "chunk blobs are little-endian arrays written with memcpy");

template <typename T>
std::span<const std::byte> as_bytes(const std::vector<T>& v) {
  return std::as_bytes(std::span<const T>(v));
}

template <typename T>
std::vector<T> from_bytes(std::span<const std::byte> bytes, std::size_t expected,
                          std::string_view what, std::int64_t chunk) {
  if (bytes.size() != expected * sizeof(T)) {
    throw Error("corrupt chunk " + std::to_string(chunk) + ": " + std::string(what) + " has " +
                std::to_string(bytes.size()) + " bytes, expected " +
                std::to_string(expected * sizeof(T)) + " (run `anemone check`)");
  }
  std::vector<T> out(expected);
  if (expected) std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

void validate_name(std::string_view name) {
  if (name.empty()) throw Error("a mission name must not be empty");
  if (name.size() > 200) throw Error("a mission name must be at most 200 bytes");
  // Names are data: anything else is stored verbatim (SQL binds it, CSV quotes it, reports
  // escape it). A NUL byte alone cannot be: SQLite's text ends at it.
  if (name.find('\0') != std::string_view::npos) {
    throw Error("a mission name must not contain a NUL byte");
  }
}

MissionInfo read_mission(schema::Statement& s) {
  MissionInfo m;
  m.id = s.column_int(0);
  m.meta.name = s.column_text(1);
  m.meta.vehicle = s.column_text(2);
  m.meta.site = s.column_text(3);
  m.meta.task = s.column_text(4);
  m.meta.notes = s.column_text(5);
  m.state = parse_mission_state(s.column_text(6));
  m.created_at = s.column_text(7);
  if (!s.is_null(8)) m.closed_at = s.column_text(8);
  return m;
}

constexpr std::string_view kMissionColumns =
    "id, name, vehicle, site, task, notes, state, created_at, closed_at";

}  // namespace

std::string_view to_string(Role role) {
  switch (role) {
    case Role::Control:
      return "control";
    case Role::State:
      return "state";
    case Role::Other:
      return "other";
  }
  return "other";
}

Role parse_role(std::string_view text) {
  if (text == "control") return Role::Control;
  if (text == "state") return Role::State;
  if (text == "other") return Role::Other;
  throw Error("unknown channel role '" + std::string(text) +
              "' (expected control, state or other)");
}

std::string_view to_string(ControlMode mode) {
  switch (mode) {
    case ControlMode::Autopilot:
      return "autopilot";
    case ControlMode::Pilot:
      return "pilot";
    case ControlMode::OpenLoop:
      return "open_loop";
  }
  return "pilot";
}

ControlMode parse_control_mode(std::string_view text) {
  if (text == "autopilot") return ControlMode::Autopilot;
  if (text == "pilot") return ControlMode::Pilot;
  if (text == "open_loop") return ControlMode::OpenLoop;
  throw Error("unknown control mode '" + std::string(text) +
              "' (expected autopilot, pilot or open_loop)");
}

std::string_view to_string(MissionState state) {
  switch (state) {
    case MissionState::Recording:
      return "recording";
    case MissionState::Closed:
      return "closed";
    case MissionState::Recovered:
      return "recovered";
  }
  return "closed";
}

MissionState parse_mission_state(std::string_view text) {
  if (text == "recording") return MissionState::Recording;
  if (text == "closed") return MissionState::Closed;
  if (text == "recovered") return MissionState::Recovered;
  throw Error("unknown mission state '" + std::string(text) + "'");
}

std::string_view to_string(GapKind kind) {
  switch (kind) {
    case GapKind::Drop:
      return "drop";
    case GapKind::Hole:
      return "hole";
    case GapKind::Crash:
      return "crash";
  }
  return "hole";
}

static GapKind parse_gap_kind(std::string_view text) {
  if (text == "drop") return GapKind::Drop;
  if (text == "crash") return GapKind::Crash;
  return GapKind::Hole;
}

void SampleBatch::clear() {
  recv_ns.clear();
  src_ns.clear();
  seq.clear();
  values.clear();
}

void SampleBatch::add(std::int64_t recv, std::optional<std::int64_t> src,
                      std::optional<std::int64_t> sequence, std::span<const double> row) {
  recv_ns.push_back(recv);
  if (src) src_ns.push_back(*src);
  if (sequence) seq.push_back(*sequence);
  values.insert(values.end(), row.begin(), row.end());
}

// ---- missions --------------------------------------------------------------------------------

MissionInfo MissionStore::create_mission(const MissionMeta& meta, MissionState state) {
  validate_name(meta.name);
  if (find_mission(meta.name)) {
    throw Error("a mission named '" + meta.name + "' already exists");
  }
  auto s = db_.prepare(
      "INSERT INTO missions (name, vehicle, site, task, notes, state, created_at) "
      "VALUES (?, ?, ?, ?, ?, ?, ?)");
  s.bind(1, meta.name).bind(2, meta.vehicle).bind(3, meta.site).bind(4, meta.task);
  s.bind(5, meta.notes).bind(6, to_string(state)).bind(7, utc_now_iso8601());
  s.run();
  return get_mission(meta.name);
}

std::optional<MissionInfo> MissionStore::find_mission(std::string_view name) {
  auto s = db_.prepare("SELECT " + std::string(kMissionColumns) + " FROM missions WHERE name = ?");
  s.bind(1, name);
  if (!s.step()) return std::nullopt;
  return read_mission(s);
}

MissionInfo MissionStore::get_mission(std::string_view name) {
  if (auto m = find_mission(name)) return *m;
  throw Error("no mission named '" + std::string(name) + "' in " + db_.path().string() +
              " (`anemone missions` lists them)");
}

std::vector<MissionInfo> MissionStore::list_missions() {
  auto s = db_.prepare("SELECT " + std::string(kMissionColumns) + " FROM missions ORDER BY id");
  std::vector<MissionInfo> out;
  while (s.step()) out.push_back(read_mission(s));
  return out;
}

void MissionStore::rename_mission(std::string_view old_name, std::string_view new_name) {
  validate_name(new_name);
  schema::Transaction tx(db_);
  MissionInfo m = get_mission(old_name);
  if (find_mission(new_name)) {
    throw Error("a mission named '" + std::string(new_name) + "' already exists");
  }
  auto s = db_.prepare("UPDATE missions SET name = ? WHERE id = ?");
  s.bind(1, new_name).bind(2, m.id).run();
  tx.commit();
}

void MissionStore::delete_mission(std::string_view name) {
  schema::Transaction tx(db_);
  MissionInfo m = get_mission(name);
  auto s = db_.prepare("DELETE FROM missions WHERE id = ?");
  s.bind(1, m.id).run();
  tx.commit();
}

void MissionStore::set_state(std::int64_t mission_id, MissionState state) {
  auto s = db_.prepare("UPDATE missions SET state = ?, closed_at = ? WHERE id = ?");
  s.bind(1, to_string(state));
  if (state == MissionState::Recording) {
    s.bind_null(2);
  } else {
    s.bind(2, utc_now_iso8601());
  }
  s.bind(3, mission_id).run();
}

// ---- streams ---------------------------------------------------------------------------------

std::int64_t MissionStore::add_stream(std::int64_t mission_id, const StreamSpec& spec) {
  if (spec.name.empty()) throw Error("a stream name must not be empty");
  if (spec.channels.empty()) throw Error("stream '" + spec.name + "' has no channels");
  if (find_stream(mission_id, spec.name)) {
    throw Error("the mission already has a stream named '" + spec.name + "'");
  }
  auto s = db_.prepare(
      "INSERT INTO streams (mission_id, name, source, has_source_time) VALUES (?, ?, ?, ?)");
  s.bind(1, mission_id)
      .bind(2, spec.name)
      .bind(3, spec.source)
      .bind(4, spec.has_source_time ? 1 : 0);
  s.run();
  std::int64_t stream_id = db_.last_insert_rowid();
  auto c = db_.prepare(
      "INSERT INTO channels (stream_id, position, name, role, unit, resolution, is_angle) "
      "VALUES (?, ?, ?, ?, ?, ?, ?)");
  for (std::size_t i = 0; i < spec.channels.size(); ++i) {
    const ChannelSpec& ch = spec.channels[i];
    if (ch.name.empty()) throw Error("stream '" + spec.name + "' has a channel without a name");
    try {
      c.bind(1, stream_id).bind(2, static_cast<std::int64_t>(i)).bind(3, ch.name);
      c.bind(4, to_string(ch.role)).bind(5, ch.unit).bind(6, ch.resolution);
      c.bind(7, ch.is_angle ? 1 : 0);
      c.run();
    } catch (const schema::DatabaseError& e) {
      c.reset();
      if (e.is_constraint()) {
        throw Error("stream '" + spec.name + "' declares channel '" + ch.name + "' twice");
      }
      throw;
    }
  }
  return stream_id;
}

std::vector<StreamInfo> MissionStore::streams(std::int64_t mission_id) {
  std::vector<StreamInfo> out;
  auto s = db_.prepare(
      "SELECT s.id, s.name, s.source, s.has_source_time, "
      "  (SELECT COALESCE(SUM(count), 0) FROM chunks WHERE stream_id = s.id), "
      "  (SELECT MIN(first_ns) FROM chunks WHERE stream_id = s.id), "
      "  (SELECT MAX(last_ns) FROM chunks WHERE stream_id = s.id) "
      "FROM streams s WHERE s.mission_id = ? ORDER BY s.id");
  s.bind(1, mission_id);
  while (s.step()) {
    StreamInfo info;
    info.id = s.column_int(0);
    info.mission_id = mission_id;
    info.spec.name = s.column_text(1);
    info.spec.source = s.column_text(2);
    info.spec.has_source_time = s.column_int(3) != 0;
    info.samples = s.column_int(4);
    info.first_ns = s.column_optional_int(5);
    info.last_ns = s.column_optional_int(6);
    out.push_back(std::move(info));
  }
  auto c = db_.prepare(
      "SELECT name, role, unit, resolution, is_angle FROM channels WHERE stream_id = ? "
      "ORDER BY position");
  for (StreamInfo& info : out) {
    c.bind(1, info.id);
    while (c.step()) {
      ChannelSpec ch;
      ch.name = c.column_text(0);
      ch.role = parse_role(c.column_text(1));
      ch.unit = c.column_text(2);
      ch.resolution = c.column_optional_double(3);
      ch.is_angle = c.column_int(4) != 0;
      info.spec.channels.push_back(std::move(ch));
    }
    c.reset();
  }
  return out;
}

std::optional<StreamInfo> MissionStore::find_stream(std::int64_t mission_id,
                                                    std::string_view name) {
  for (StreamInfo& info : streams(mission_id)) {
    if (info.spec.name == name) return std::move(info);
  }
  return std::nullopt;
}

// ---- samples ---------------------------------------------------------------------------------

void MissionStore::append(std::int64_t stream_id, const SampleBatch& batch) {
  if (batch.empty()) return;
  const std::size_t n = batch.size();
  auto info = db_.prepare(
      "SELECT has_source_time, (SELECT COUNT(*) FROM channels WHERE stream_id = streams.id) "
      "FROM streams WHERE id = ?");
  info.bind(1, stream_id);
  if (!info.step()) throw Error("no stream with id " + std::to_string(stream_id));
  const bool has_src = info.column_int(0) != 0;
  const auto channels = static_cast<std::size_t>(info.column_int(1));
  if (batch.channels != channels || batch.values.size() != n * channels) {
    throw Error("batch has " + std::to_string(batch.channels) + " channels, the stream " +
                std::to_string(channels));
  }
  if (has_src != !batch.src_ns.empty() || (has_src && batch.src_ns.size() != n)) {
    throw Error("batch source times do not match the stream's declaration");
  }
  if (!batch.seq.empty() && batch.seq.size() != n) {
    throw Error("batch has sequence numbers for only some samples");
  }
  std::int64_t first = batch.recv_ns.front();
  std::int64_t last = first;
  for (std::int64_t t : batch.recv_ns) {
    first = std::min(first, t);
    last = std::max(last, t);
  }
  auto s = db_.prepare(
      "INSERT INTO chunks (stream_id, first_ns, last_ns, count, recv_ns, src_ns, seq, vals) "
      "VALUES (?, ?, ?, ?, ?, ?, ?, ?)");
  s.bind(1, stream_id).bind(2, first).bind(3, last).bind(4, static_cast<std::int64_t>(n));
  s.bind_blob(5, as_bytes(batch.recv_ns));
  if (has_src) {
    s.bind_blob(6, as_bytes(batch.src_ns));
  } else {
    s.bind_null(6);
  }
  if (!batch.seq.empty()) {
    s.bind_blob(7, as_bytes(batch.seq));
  } else {
    s.bind_null(7);
  }
  s.bind_blob(8, as_bytes(batch.values));
  s.run();
}

SampleBatch MissionStore::read(std::int64_t stream_id) {
  SampleBatch out;
  auto c = db_.prepare("SELECT COUNT(*) FROM channels WHERE stream_id = ?");
  c.bind(1, stream_id);
  c.step();
  out.channels = static_cast<std::size_t>(c.column_int(0));
  auto s = db_.prepare(
      "SELECT id, count, recv_ns, src_ns, seq, vals FROM chunks WHERE stream_id = ? ORDER BY id");
  s.bind(1, stream_id);
  bool any_src = false;
  bool any_seq = false;
  bool first = true;
  while (s.step()) {
    std::int64_t id = s.column_int(0);
    auto n = static_cast<std::size_t>(s.column_int(1));
    auto recv = from_bytes<std::int64_t>(s.column_blob(2), n, "receive times", id);
    out.recv_ns.insert(out.recv_ns.end(), recv.begin(), recv.end());
    bool has_src = !s.is_null(3);
    bool has_seq = !s.is_null(4);
    if (first) {
      any_src = has_src;
      any_seq = has_seq;
      first = false;
    }
    if (has_src != any_src) throw Error("corrupt stream: source times in only some chunks");
    if (has_src) {
      auto src = from_bytes<std::int64_t>(s.column_blob(3), n, "source times", id);
      out.src_ns.insert(out.src_ns.end(), src.begin(), src.end());
    }
    // Sequence numbers may be present in some chunks only (e.g. UDP lines that omit them);
    // such a stream is read without them.
    if (has_seq && any_seq) {
      auto seq = from_bytes<std::int64_t>(s.column_blob(4), n, "sequence numbers", id);
      out.seq.insert(out.seq.end(), seq.begin(), seq.end());
    } else {
      any_seq = false;
    }
    auto vals = from_bytes<double>(s.column_blob(5), n * out.channels, "values", id);
    out.values.insert(out.values.end(), vals.begin(), vals.end());
  }
  if (!any_seq) out.seq.clear();
  return out;
}

// ---- gaps, events, imports -------------------------------------------------------------------

void MissionStore::add_gap(std::int64_t mission_id, const GapRecord& gap) {
  auto s = db_.prepare(
      "INSERT INTO gaps (mission_id, stream_id, kind, start_ns, end_ns, lost, note) "
      "VALUES (?, ?, ?, ?, ?, ?, ?)");
  s.bind(1, mission_id).bind(2, gap.stream_id).bind(3, to_string(gap.kind));
  s.bind(4, gap.start_ns).bind(5, gap.end_ns).bind(6, gap.lost).bind(7, gap.note);
  s.run();
}

std::vector<GapRecord> MissionStore::gaps(std::int64_t mission_id) {
  auto s = db_.prepare(
      "SELECT stream_id, kind, start_ns, end_ns, lost, note FROM gaps WHERE mission_id = ? "
      "ORDER BY start_ns, id");
  s.bind(1, mission_id);
  std::vector<GapRecord> out;
  while (s.step()) {
    GapRecord g;
    g.stream_id = s.column_optional_int(0);
    g.kind = parse_gap_kind(s.column_text(1));
    g.start_ns = s.column_int(2);
    g.end_ns = s.column_int(3);
    g.lost = s.column_int(4);
    g.note = s.column_text(5);
    out.push_back(std::move(g));
  }
  return out;
}

void MissionStore::add_event(std::int64_t mission_id, std::string_view kind,
                             std::string_view message) {
  auto s = db_.prepare("INSERT INTO events (mission_id, at, kind, message) VALUES (?, ?, ?, ?)");
  s.bind(1, mission_id).bind(2, utc_now_iso8601()).bind(3, kind).bind(4, message).run();
}

void MissionStore::set_axis_control(std::int64_t mission_id, const std::vector<AxisControl>& axes) {
  for (std::size_t i = 0; i < axes.size(); ++i) {
    if (axes[i].axis.empty()) throw Error("an axis of the control record has no name");
    for (std::size_t j = 0; j < i; ++j) {
      if (axes[j].axis == axes[i].axis) {
        throw Error("axis '" + axes[i].axis + "' appears twice in the control record");
      }
    }
  }
  db_.prepare("DELETE FROM axis_control WHERE mission_id = ?").bind(1, mission_id).run();
  auto s = db_.prepare(
      "INSERT INTO axis_control (mission_id, position, axis, mode, note) VALUES (?, ?, ?, ?, ?)");
  for (std::size_t i = 0; i < axes.size(); ++i) {
    s.bind(1, mission_id).bind(2, static_cast<std::int64_t>(i)).bind(3, axes[i].axis);
    s.bind(4, to_string(axes[i].mode)).bind(5, axes[i].note).run();
  }
}

std::vector<AxisControl> MissionStore::axis_control(std::int64_t mission_id) {
  auto s = db_.prepare(
      "SELECT axis, mode, note FROM axis_control WHERE mission_id = ? ORDER BY position");
  s.bind(1, mission_id);
  std::vector<AxisControl> out;
  while (s.step()) {
    out.push_back({s.column_text(0), parse_control_mode(s.column_text(1)), s.column_text(2)});
  }
  return out;
}

bool MissionStore::has_import(std::int64_t mission_id, std::string_view sha256) {
  auto s = db_.prepare("SELECT 1 FROM imports WHERE mission_id = ? AND sha256 = ?");
  s.bind(1, mission_id).bind(2, sha256);
  return s.step();
}

void MissionStore::add_import(std::int64_t mission_id, const ImportRecord& r) {
  auto s = db_.prepare(
      "INSERT INTO imports (mission_id, stream_name, file_name, sha256, rows, skipped, "
      "imported_at) VALUES (?, ?, ?, ?, ?, ?, ?)");
  s.bind(1, mission_id).bind(2, r.stream_name).bind(3, r.file_name).bind(4, r.sha256);
  s.bind(5, r.rows).bind(6, r.skipped).bind(7, utc_now_iso8601()).run();
}

std::vector<ImportRecord> MissionStore::imports(std::int64_t mission_id) {
  auto s = db_.prepare(
      "SELECT stream_name, file_name, sha256, rows, skipped FROM imports WHERE mission_id = ? "
      "ORDER BY id");
  s.bind(1, mission_id);
  std::vector<ImportRecord> out;
  while (s.step()) {
    out.push_back(
        {s.column_text(0), s.column_text(1), s.column_text(2), s.column_int(3), s.column_int(4)});
  }
  return out;
}

std::optional<std::int64_t> MissionStore::origin_ns(std::int64_t mission_id) {
  auto s = db_.prepare(
      "SELECT MIN(c.first_ns) FROM chunks c JOIN streams s ON s.id = c.stream_id "
      "WHERE s.mission_id = ?");
  s.bind(1, mission_id);
  s.step();
  return s.column_optional_int(0);
}

}  // namespace anemone::logger
