#pragma once
// Synchronized datasets: a mission's streams resampled onto one time grid, split into segments
// at gaps, stored in the database with a content hash, and loaded as Eigen matrices.
//
// This is the interface the analysis library uses. A Dataset owns its matrices; it has no tie to
// the database once loaded.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/logger/store.hpp"

namespace anemone::logger {

struct DatasetChannel {
  std::string name;    // e.g. "tau_x", "depth", "heading", "depth_rate"
  std::string stream;  // stream it came from ("" for a derived channel)
  Role role = Role::State;
  std::string unit;
  bool is_angle = false;  // unwrapped in the dataset (continuous, may exceed 360 deg)
  bool derived = false;   // computed by the synchronizer (rates)
};

// The mission time (time_s, seconds) of sample `row` of a segment whose row 0 is at
// `segment_start_s` on a grid of `rate_hz`: (round(segment_start_s * rate_hz) + row) / rate_hz,
// from the integer grid index. This is the one formula for grid times: every file that carries
// them (export, eval --export-predictions, predict) writes the same text for the same sample,
// so files join on time_s (start + row / rate differs in the last digits: -141.70000000000002
// against -141.7).
inline double grid_time_s(double segment_start_s, double rate_hz, std::int64_t row) {
  return static_cast<double>(std::llround(segment_start_s * rate_hz) + row) / rate_hz;
}

struct Segment {
  double start_s = 0.0;  // grid time of row 0, seconds from the mission's origin
  Eigen::MatrixXd data;  // samples x channels, row k at grid_time_s(start_s, rate_hz, k)
  std::int64_t samples() const { return data.rows(); }
  double end_s(double rate_hz) const { return grid_time_s(start_s, rate_hz, data.rows() - 1); }
};

enum class Clock { Receive, Source };
// "receive" or "source".
std::string_view to_string(Clock clock);
// Parses "receive" or "source"; throws Error naming the accepted values otherwise.
Clock parse_clock(std::string_view text);

// The channel a derived rate channel is computed from: "depth" for "depth_rate"; nothing when
// `name` is not of the form <channel>_rate. The one naming rule for derived channels.
std::optional<std::string> derived_rate_base(std::string_view name);

struct SyncOptions {
  double rate_hz = 20.0;
  // Per stream: which clock puts its samples on the grid. Missing: Clock::Source for a stream
  // that has source times, Clock::Receive otherwise (docs/sync.md, "Clocks").
  std::map<std::string, Clock> clocks;
  // Per stream: a given offset in seconds added to the stream's times after clock selection.
  // Missing: for a source-clock stream, estimated as the 5th percentile of (receive - source)
  // over its rows, which maps source times onto the receive clock at the fastest deliveries'
  // lag (docs/sync.md); 0 for a receive-clock stream.
  std::map<std::string, double> offsets_s;
  double max_gap_s = 1.0;             // a longer hole in any used stream splits the dataset
  std::vector<std::string> derive;    // "depth_rate", "heading_rate", ... (<channel>_rate)
  std::vector<std::string> channels;  // channels to include; empty: all channels
  // Derived rates: Savitzky-Golay first derivative (local quadratic fit) over a centred window
  // of this length in seconds, i.e. half-width m = max(1, round(derive_window_s * rate_hz / 2))
  // grid points; the window shrinks symmetrically near segment edges (docs/sync.md).
  double derive_window_s = 0.5;

  // Throws Error explaining the first invalid setting (rate, gap, window not finite and > 0).
  void validate() const;
};

// What the synchronizer did, for the user and for provenance.
struct SyncReport {
  struct StreamUse {
    std::string stream;
    Clock clock = Clock::Receive;
    double offset_s = 0.0;
    bool offset_estimated = false;
    std::int64_t samples_used = 0;
    std::int64_t samples_dropped = 0;  // rows not used: see the refinement below
    std::string notes;
    // Refinement of samples_dropped: rows are sorted by the chosen (offset) time, stably; a row
    // earlier than one stored before it counts in out_of_order (it is kept, in time order); of
    // rows sharing one time the last stored is kept and the others count in duplicates
    // (dropped). non_finite counts channel values (not rows) skipped as "no reading".
    // samples_dropped = duplicates + rows none of whose used channels had a finite value.
    std::int64_t duplicates = 0;
    std::int64_t out_of_order = 0;
    std::int64_t non_finite = 0;
    // Span of the stream's used readings on the chosen clock, mission seconds.
    double first_s = 0.0;
    double last_s = 0.0;
  };
  std::vector<StreamUse> streams;
  struct Cut {
    double start_s = 0.0;  // hole between these times (mission time)
    double end_s = 0.0;
    std::string stream;
    // Channels of the stream with this hole; empty when every used channel of the stream has it
    // (a hole in the stream's rows).
    std::vector<std::string> channels;
  };
  std::vector<Cut> cuts;
  std::int64_t grid_points_total = 0;  // points of the full grid from first to last time
  std::int64_t grid_points_kept = 0;   // points inside segments
  std::string derivative_method;       // stated smoothing of derived rates
  // Grid points of segments shorter than 2 samples, dropped (a single point is no sequence).
  std::int64_t short_segment_points = 0;
  // The mission's timeline (timeline.hpp): Clock::Source when the receive clock did not run at
  // the vehicle's rate (a replay), with the reason in timeline_note.
  Clock timeline = Clock::Receive;
  std::string timeline_note;
  // grid_points_kept / grid_points_total, 0 for an empty grid. The full grid spans the union of
  // the used channels' readings on their chosen clocks (docs/sync.md).
  double coverage() const;
};

struct Dataset {
  std::int64_t id = 0;
  std::string mission;
  std::string hash;  // content hash (hex SHA-256) of the settings and the samples
  double rate_hz = 0.0;
  std::vector<DatasetChannel> channels;
  std::vector<Segment> segments;
  std::string config_json;  // canonical settings, as stored
  SyncReport report;
  // Time (ns) of time_s = 0 on the mission's timeline clock when the dataset was built
  // (timeline.hpp: the smallest receive time, MissionStore::origin_ns, or on a replay's source
  // timeline the smallest source time); grid time k is origin_ns + round(k * 1e9 / rate_hz) and
  // time_s = k / rate_hz.
  std::int64_t origin_ns = 0;
  std::string created_at;  // UTC ISO 8601, set by save_dataset / load_dataset

  std::int64_t samples() const;
  // Index of a channel by name; throws Error listing the available names.
  std::size_t channel_index(const std::string& name) const;
  // The given channels of one segment, samples x names.size(), in that order.
  Eigen::MatrixXd columns(const Segment& segment, const std::vector<std::string>& names) const;
  // Grid index of a segment's row 0 (start_s * rate_hz, an integer by construction).
  std::int64_t grid_index(const Segment& segment) const;
  // Mission time of row `row` of `segment`: grid_time_s(segment.start_s, rate_hz, row).
  double time_s(const Segment& segment, std::int64_t row) const;
};

// Builds a dataset from the mission's raw samples (docs/sync.md has the rules), reading them in
// one read transaction, so a recorder appending meanwhile is seen at one instant; the caller
// must not hold a transaction. Writes nothing (save_dataset stores). Throws Error when a
// requested channel or stream does not exist, a clock or offset names an unknown stream, the
// source clock is asked of a stream without source times, a stream or channel has no finite
// reading, or no segment is left.
Dataset synchronize(MissionStore& store, const MissionInfo& mission, const SyncOptions& options);

// Stores the dataset in its own transaction (idempotent: the same hash is stored once per
// mission) and sets dataset.id and dataset.created_at (those of the stored row when it existed).
void save_dataset(MissionStore& store, const MissionInfo& mission, Dataset& dataset);

// Loads a stored dataset by hash (a unique prefix is enough), or the latest one of the mission
// when `hash` is empty. Throws Error when there is none.
Dataset load_dataset(MissionStore& store, const MissionInfo& mission, const std::string& hash = "");

// Lists the mission's datasets, oldest first, without their values: each segment's `data` is a
// samples x 0 matrix, so samples(), start_s and end_s() are right but columns() is empty.
std::vector<Dataset> list_datasets(MissionStore& store, const MissionInfo& mission);

// The synchronizer's report as JSON text, exactly as stored with the dataset: {"streams": [...],
// "cuts": [...], "grid_points_total", "grid_points_kept", "short_segment_points",
// "derivative_method"}.
std::string sync_report_json(const SyncReport& report);

// The name of a mission that holds the dataset with this full hash: `preferred` when it does,
// else the first such mission by id (the mission a sweep used, renamed since); none when no
// mission holds it (deleted, or never stored).
std::optional<std::string> mission_holding_dataset(MissionStore& store, const std::string& hash,
                                                   std::string_view preferred);

// Deletes a stored dataset by hash (a unique prefix is enough). Throws Error when none matches.
void delete_dataset(MissionStore& store, const MissionInfo& mission, const std::string& hash);

}  // namespace anemone::logger
