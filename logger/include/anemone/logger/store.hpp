#pragma once
// The mission store: missions, their streams and channels, raw samples, gaps and events, in one
// SQLite database (see schema/migrations/001_mission_store.sql).
//
// Raw samples are kept exactly as received, each stream on its own clock; synchronized datasets
// are a derived product (synchronizer.hpp). Samples are appended in batches: each append() is
// one row ("chunk") holding the batch's arrays, which keeps storage near 8 bytes per value.
//
// Transactions: methods that change several rows open their own transaction unless noted;
// append() and add_gap() run inside the caller's transaction (the recorder and the importers
// commit a batch at a time). Errors: anemone::Error with a message for the user.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/schema/database.hpp"

namespace anemone::logger {

enum class Role { Control, State, Other };
std::string_view to_string(Role role);
// "control", "state" or "other"; throws Error naming the accepted values otherwise.
Role parse_role(std::string_view text);

enum class MissionState { Recording, Closed, Recovered };
std::string_view to_string(MissionState state);
MissionState parse_mission_state(std::string_view text);

struct ChannelSpec {
  std::string name;
  Role role = Role::State;
  std::string unit;
  std::optional<double> resolution;  // quantization step in `unit` (0.1 m, 0.5 deg)
  bool is_angle = false;             // wraps; unwrapped before interpolation
};

struct StreamSpec {
  std::string name;
  std::string source;            // "udp", "nmea", "import", "simulator", ...
  bool has_source_time = false;  // samples carry the vehicle's own time stamp
  std::vector<ChannelSpec> channels;
};

struct MissionMeta {
  std::string name;
  std::string vehicle;
  std::string site;
  std::string task;
  std::string notes;
};

// How one axis of the vehicle was commanded while a mission was recorded. What a model can learn
// from the commands depends on it: an autopilot's commands mirror the disturbances it cancels
// (closed loop), a pilot's stick follows a plan and what the pilot sees, and an identification
// trial's open-loop commands are independent of the state.
enum class ControlMode { Autopilot, Pilot, OpenLoop };
std::string_view to_string(ControlMode mode);  // "autopilot", "pilot", "open_loop"
// The inverse of to_string; throws Error naming the accepted values otherwise.
ControlMode parse_control_mode(std::string_view text);

struct AxisControl {
  std::string axis;  // "surge", "depth", "heading", ...
  ControlMode mode = ControlMode::Pilot;
  std::string note;  // exceptions to the mode, for a reader ("autopilot outside 2-20 m: 0 s")
};

struct MissionInfo {
  std::int64_t id = 0;
  MissionMeta meta;
  MissionState state = MissionState::Recording;
  std::string created_at;  // UTC ISO 8601
  std::optional<std::string> closed_at;
};

struct StreamInfo {
  std::int64_t id = 0;
  std::int64_t mission_id = 0;
  StreamSpec spec;
  std::int64_t samples = 0;              // stored sample rows
  std::optional<std::int64_t> first_ns;  // receive-time span, nullopt when empty
  std::optional<std::int64_t> last_ns;
};

// A batch of samples of one stream. Times are nanoseconds (receive: since the Unix epoch for
// live data and ROS exports; any fixed origin for row-number time bases).
struct SampleBatch {
  std::size_t channels = 0;
  std::vector<std::int64_t> recv_ns;
  std::vector<std::int64_t> src_ns;  // empty, or one per sample
  std::vector<std::int64_t> seq;     // empty, or one per sample
  std::vector<double> values;        // size() x channels, row-major

  std::size_t size() const { return recv_ns.size(); }
  bool empty() const { return recv_ns.empty(); }
  double value(std::size_t sample, std::size_t channel) const {
    return values[sample * channels + channel];
  }
  void clear();
  // Appends one sample. `src` and `seq` must be given for every sample of the batch or for none.
  void add(std::int64_t recv, std::optional<std::int64_t> src, std::optional<std::int64_t> seq,
           std::span<const double> row);
};

enum class GapKind { Drop, Hole, Crash };
std::string_view to_string(GapKind kind);

struct GapRecord {
  std::optional<std::int64_t> stream_id;  // nullopt: the whole mission
  GapKind kind = GapKind::Hole;
  std::int64_t start_ns = 0;
  std::int64_t end_ns = 0;
  std::int64_t lost = 0;  // samples known to be missing (sequence numbers)
  std::string note;
};

struct ImportRecord {
  std::string stream_name;
  std::string file_name;
  std::string sha256;
  std::int64_t rows = 0;
  std::int64_t skipped = 0;
};

class MissionStore {
 public:
  // `db` must outlive the store.
  explicit MissionStore(schema::Database& db) : db_(db) {}

  // Throws Error when the name is taken or invalid (empty, control characters, over 200 bytes).
  MissionInfo create_mission(const MissionMeta& meta, MissionState state = MissionState::Recording);
  std::optional<MissionInfo> find_mission(std::string_view name);
  // Throws Error "no mission named 'X'" listing how to see the missions.
  MissionInfo get_mission(std::string_view name);
  std::vector<MissionInfo> list_missions();
  void rename_mission(std::string_view old_name, std::string_view new_name);
  // Deletes the mission and everything derived from it (streams, samples, datasets).
  void delete_mission(std::string_view name);
  void set_state(std::int64_t mission_id, MissionState state);

  // Adds a stream with its channels (caller's transaction or none). Throws Error when a stream of
  // that name exists in the mission.
  std::int64_t add_stream(std::int64_t mission_id, const StreamSpec& spec);
  std::optional<StreamInfo> find_stream(std::int64_t mission_id, std::string_view name);
  std::vector<StreamInfo> streams(std::int64_t mission_id);

  // Appends a batch as one chunk (caller's transaction). Throws Error when the batch's channel
  // count differs from the stream's or its source-time presence differs from has_source_time.
  void append(std::int64_t stream_id, const SampleBatch& batch);
  // All samples of a stream, in stored order (chunks by id, samples within each chunk).
  SampleBatch read(std::int64_t stream_id);

  void add_gap(std::int64_t mission_id, const GapRecord& gap);
  std::vector<GapRecord> gaps(std::int64_t mission_id);
  void add_event(std::int64_t mission_id, std::string_view kind, std::string_view message);

  // Records how each axis was commanded (caller's transaction or none), replacing what was
  // recorded before for the mission. Throws Error for an empty or repeated axis name.
  void set_axis_control(std::int64_t mission_id, const std::vector<AxisControl>& axes);
  // In the order given to set_axis_control; empty when nothing was recorded (a recording or an
  // import: unknown).
  std::vector<AxisControl> axis_control(std::int64_t mission_id);

  // Import provenance: whether this content is already in the mission, and recording it.
  bool has_import(std::int64_t mission_id, std::string_view sha256);
  void add_import(std::int64_t mission_id, const ImportRecord& record);
  std::vector<ImportRecord> imports(std::int64_t mission_id);

  // The mission's time origin: the smallest receive time of any stored sample.
  std::optional<std::int64_t> origin_ns(std::int64_t mission_id);

  schema::Database& database() { return db_; }

 private:
  schema::Database& db_;
};

}  // namespace anemone::logger
