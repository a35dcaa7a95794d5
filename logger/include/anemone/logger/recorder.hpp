#pragma once
// The live recorder: reads samples from its sources and commits them to the mission store in
// batches, while holding the mission's lock.
//
// Durability: the database should be opened with OpenOptions::full_sync (synchronous=FULL), so
// that a committed batch survives a power cut. A batch is committed when it holds
// RecorderOptions::commit_samples samples or when the oldest of its samples has waited
// commit_interval (200 ms), whichever comes first, also when traffic stops (the wait in poll()
// ends at the commit deadline). A SIGKILL or a power cut therefore loses at most the samples
// received during the last commit interval (plus what sat unread in the socket's queue).
// Nothing is stored twice: a batch is one transaction, appended once. A commit that fails for a
// busy database is retried at the next deadline with the batch kept; one that the storage refuses
// (disk full, read-only, I/O error) ends run() with an Error saying so, what was committed
// before untouched and readable.
//
// Sequence numbers: per stream, a jump from n to n + k (k > 1) is recorded as a gap of kind
// Drop with lost = k - 1, from the receive time of n to that of n + k. A number at most 1024
// below the last one is counted as late (reordered or duplicated; stored all the same); a
// larger step back is a sender restart (counted; tracking resumes from it).
//
// Mission: created in state recording (an existing one is refused unless options.append, and
// a mission another recorder holds is refused by MissionLock); streams are created when their
// first sample is committed, so a mission has no empty streams. run() ends, on the stop signal
// or when every source has ended, by reading what the sources still hold, committing it, and
// closing the mission (state closed). If the process dies instead, the mission stays
// recording until `anemone check --recover` marks it recovered.
//
// Threading: one thread; construct, add sources and run() on it. Signals: the recorder does no
// work in a signal handler; StopSignals turns SIGINT, SIGTERM and SIGHUP into a readable
// descriptor (signalfd) that run() polls with the sources.

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/logger/lock.hpp"
#include "anemone/logger/source.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/logger/vehicle_config.hpp"

namespace anemone::logger {

enum class StatusFormat { None, Text, Json };

struct RecorderOptions {
  MissionMeta meta;     // meta.name is the mission; vehicle defaults to the config's vehicle
  bool append = false;  // record into an existing mission (same stream layouts required)
  std::chrono::milliseconds commit_interval{200};  // 1 ms .. 200 ms
  std::size_t commit_samples = 2000;               // commit earlier when a batch holds this many
  std::chrono::milliseconds status_interval{1000};
  StatusFormat status_format = StatusFormat::Text;
  // Receives each status line (without newline); unset: no status lines.
  std::function<void(const std::string&)> on_status;
  // StreamSpec::source for streams whose config names none, e.g. "udp" or "udp+nmea".
  std::string source_label = "udp";

  // Throws Error saying which option is out of range and why.
  void validate() const;
};

struct StreamSummary {
  std::string name;
  std::int64_t samples = 0;   // received and committed
  std::int64_t drops = 0;     // sequence gaps recorded
  std::int64_t lost = 0;      // samples missing in those gaps
  std::int64_t late = 0;      // out-of-order or duplicate sequence numbers
  std::int64_t restarts = 0;  // large backward steps in the sequence
};

struct RecorderSummary {
  std::string mission;
  MissionState state = MissionState::Recording;
  std::string stop_reason;  // "signal SIGINT", "end of input", ...
  std::vector<StreamSummary> streams;
  SourceCounters input;  // summed over the sources
  std::int64_t commits = 0;
  std::int64_t failed_commits = 0;  // retried with the batch kept
  double duration_s = 0;

  std::int64_t samples() const;
};

// The configuration a recording uses: `config` with source time switched off for every stream
// that NMEA input feeds (NMEA heading and depth sentences carry no usable time stamp).
VehicleConfig recording_config(const VehicleConfig& config, bool with_nmea);

class Recorder final : public SampleSink {
 public:
  // Creates (or, with options.append, reopens) the mission and takes its lock. `db` and
  // `config` must outlive the recorder; `db` is a file database (the lock lives beside it).
  // Throws Error: mission exists without append, lock held by another recorder, stream layout
  // of an appended mission differs from `config`, invalid options.
  Recorder(schema::Database& db, const VehicleConfig& config, RecorderOptions options);
  ~Recorder() override;
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  void add_source(std::unique_ptr<Source> source);
  const std::vector<std::unique_ptr<Source>>& sources() const { return sources_; }
  const MissionInfo& mission() const { return mission_; }

  // Records until `stop_fd` (a signalfd, or a pipe's read end; -1 for none) becomes readable
  // or every source has ended; then commits, closes the mission and releases the lock. Call
  // once. `stop_reason` names the signal when `stop_fd` is a StopSignals descriptor.
  RecorderSummary run(int stop_fd, const std::function<std::string()>& stop_reason = {});

  // SampleSink: the sources call this.
  void on_sample(const Sample& sample) override;

 private:
  struct StreamState;
  void commit_pending();
  void emit_status(bool final_line);
  std::int64_t pending() const { return pending_; }

  schema::Database& db_;
  MissionStore store_;
  const VehicleConfig& config_;
  RecorderOptions options_;
  MissionInfo mission_;
  std::unique_ptr<MissionLock> lock_;
  std::vector<std::unique_ptr<Source>> sources_;
  std::vector<StreamState> streams_;
  std::vector<GapRecord> pending_gaps_;  // stream_id holds the stream's index until committed
  std::int64_t pending_ = 0;
  std::chrono::steady_clock::time_point started_;
  std::chrono::steady_clock::time_point last_commit_;
  std::chrono::steady_clock::time_point last_status_;
  std::optional<std::chrono::steady_clock::time_point> first_pending_;
  std::int64_t commits_ = 0;
  std::int64_t failed_commits_ = 0;
  std::string commit_error_;
  std::string storage_error_;  // set by a commit the storage refused: run() stops
  bool ran_ = false;
};

// Blocks SIGINT, SIGTERM and SIGHUP in the calling thread (construct it before starting any
// thread, so that every thread inherits the mask) and delivers them through a signalfd.
// The destructor restores the previous mask.
class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  int fd() const { return fd_; }
  // Reads the pending signal's name ("SIGTERM"), or "" when none is pending.
  std::string take();

 private:
  int fd_ = -1;
  unsigned char old_mask_[128] = {};  // a sigset_t, kept opaque to spare users <signal.h>
};

}  // namespace anemone::logger
