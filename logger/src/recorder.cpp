#include "anemone/logger/recorder.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <algorithm>
#include <cassert>
#include <cerrno>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "anemone/schema/clock.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::logger {

using Clock = std::chrono::steady_clock;

namespace {

constexpr std::int64_t kLateWindow = 1024;

double seconds_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

}  // namespace

struct Recorder::StreamState {
  std::optional<std::int64_t> id;  // stream row, once created
  SampleBatch batch;
  std::optional<std::int64_t> last_seq;
  std::int64_t last_recv_ns = 0;
  StreamSummary summary;
  std::int64_t received = 0;            // all samples handed in (committed or pending)
  std::int64_t received_at_status = 0;  // for the rate over the last status interval
};

std::int64_t RecorderSummary::samples() const {
  std::int64_t n = 0;
  for (const auto& s : streams) n += s.samples;
  return n;
}

void RecorderOptions::validate() const {
  if (meta.name.empty()) throw Error("a recording needs a mission name (--mission NAME)");
  if (commit_interval.count() < 1 || commit_interval.count() > 200) {
    throw Error(
        "the commit interval must be from 1 to 200 ms (a crash loses at most one "
        "interval of data), not " +
        std::to_string(commit_interval.count()) + " ms");
  }
  if (commit_samples < 1 || commit_samples > 1'000'000) {
    throw Error("the commit batch size must be from 1 to 1000000 samples, not " +
                std::to_string(commit_samples));
  }
  if (status_interval.count() < 10) throw Error("the status interval must be at least 10 ms");
}

VehicleConfig recording_config(const VehicleConfig& config, bool with_nmea) {
  VehicleConfig out = config;
  if (with_nmea) {
    for (auto& s : out.streams) {
      if (s.has_nmea()) s.has_source_time = false;
    }
  }
  return out;
}

Recorder::Recorder(schema::Database& db, const VehicleConfig& config, RecorderOptions options)
    : db_(db), store_(db), config_(config), options_(std::move(options)) {
  options_.validate();
  if (options_.meta.vehicle.empty()) options_.meta.vehicle = config.vehicle;
  streams_.resize(config.streams.size());
  for (std::size_t i = 0; i < config.streams.size(); ++i) {
    streams_[i].summary.name = config.streams[i].name;
    streams_[i].batch.channels = config.streams[i].channels.size();
  }
  auto existing = store_.find_mission(options_.meta.name);
  if (existing && !options_.append) {
    throw Error("a mission named '" + options_.meta.name +
                "' already exists; record into it with --append, or choose another name");
  }
  if (!existing) {
    // The lock is taken inside the creating transaction, so that `check --recover` never sees
    // the new mission without its lock.
    schema::Transaction tx(db_);
    mission_ = store_.create_mission(options_.meta, MissionState::Recording);
    lock_ = std::make_unique<MissionLock>(db_.path(), mission_.id);
    store_.add_event(mission_.id, "recording", "recording started");
    tx.commit();
    return;
  }
  lock_ = std::make_unique<MissionLock>(db_.path(), existing->id);  // throws when held
  schema::Transaction tx(db_);
  mission_ = *existing;
  for (std::size_t i = 0; i < config.streams.size(); ++i) {
    const StreamConfig& want = config.streams[i];
    auto have = store_.find_stream(mission_.id, want.name);
    if (!have) continue;
    std::string have_names, want_names;
    for (const auto& c : have->spec.channels)
      have_names += (have_names.empty() ? "" : ", ") + c.name;
    for (const auto& c : want.channels) {
      want_names += (want_names.empty() ? "" : ", ") + c.spec.name;
    }
    if (have_names != want_names) {
      // NOLINTBEGIN(performance-inefficient-string-concatenation): error message, built once
      throw Error("cannot append to mission '" + mission_.meta.name + "': its stream '" +
                  want.name + "' has channels (" + have_names + ") but the vehicle config " +
                  "declares (" + want_names + ")");
      // NOLINTEND(performance-inefficient-string-concatenation)
    }
    if (have->spec.has_source_time != want.has_source_time) {
      throw Error("cannot append to mission '" + mission_.meta.name + "': its stream '" +
                  want.name + "' was recorded " +
                  (have->spec.has_source_time ? "with" : "without") +
                  " source time, the vehicle config (and inputs) say otherwise");
    }
    streams_[i].id = have->id;
  }
  const bool was_recording = mission_.state == MissionState::Recording;
  store_.set_state(mission_.id, MissionState::Recording);
  store_.add_event(mission_.id, "recording",
                   was_recording ? "recording resumed (--append) into a mission left recording "
                                   "by a recorder that died"
                                 : "recording resumed (--append)");
  tx.commit();
  mission_.state = MissionState::Recording;
}

Recorder::~Recorder() = default;

void Recorder::add_source(std::unique_ptr<Source> source) { sources_.push_back(std::move(source)); }

void Recorder::on_sample(const Sample& sample) {
  // A source that breaks the Sample contract (source time iff the stream declares it; a value
  // per channel) is a programmer error; in a release build the sample is dropped rather than
  // poisoning every later commit of its batch.
  const StreamConfig& spec = config_.streams[sample.stream];
  assert(spec.has_source_time == sample.src_ns.has_value());
  assert(sample.values.size() == spec.channels.size());
  if (spec.has_source_time != sample.src_ns.has_value() ||
      sample.values.size() != spec.channels.size()) {
    return;
  }
  StreamState& st = streams_[sample.stream];
  if (sample.seq) {
    // The sequence number is the datagram's, any int64: the arithmetic saturates instead of
    // overflowing (a number ahead by more than int64 holds counts as int64's maximum lost).
    const std::int64_t seq = *sample.seq;
    std::int64_t ahead = 0;  // seq - last, saturated
    if (st.last_seq && __builtin_sub_overflow(seq, *st.last_seq, &ahead)) {
      ahead = seq > *st.last_seq ? std::numeric_limits<std::int64_t>::max()
                                 : std::numeric_limits<std::int64_t>::min();
    }
    if (st.last_seq && ahead > 1) {
      const std::int64_t lost = ahead - 1;
      GapRecord gap;
      gap.stream_id = static_cast<std::int64_t>(sample.stream);
      gap.kind = GapKind::Drop;
      gap.start_ns = st.last_recv_ns;
      gap.end_ns = sample.recv_ns;
      gap.lost = lost;
      gap.note = "sequence " + std::to_string(*st.last_seq) + " to " + std::to_string(seq);
      pending_gaps_.push_back(std::move(gap));
      ++st.summary.drops;
      if (__builtin_add_overflow(st.summary.lost, lost, &st.summary.lost))
        st.summary.lost = std::numeric_limits<std::int64_t>::max();
      st.last_seq = seq;
    } else if (st.last_seq && ahead <= 0) {
      if (ahead >= -kLateWindow) {
        ++st.summary.late;
      } else {
        ++st.summary.restarts;
        st.last_seq = seq;
      }
    } else {
      st.last_seq = seq;
    }
  }
  // The store keeps sequence numbers of a chunk only when every sample has one; a batch mixing
  // lines with and without `seq` (rare: two senders) is stored without them.
  const bool batch_has_seq = st.batch.empty() || st.batch.seq.size() == st.batch.size();
  if (sample.seq && batch_has_seq) {
    st.batch.add(sample.recv_ns, sample.src_ns, sample.seq, sample.values);
  } else {
    st.batch.seq.clear();
    st.batch.add(sample.recv_ns, sample.src_ns, std::nullopt, sample.values);
  }
  st.last_recv_ns = std::max(st.last_recv_ns, sample.recv_ns);
  ++st.received;
  ++pending_;
  if (!first_pending_) first_pending_ = Clock::now();
}

void Recorder::commit_pending() {
  if (pending_ == 0 && pending_gaps_.empty()) return;
  try {
    schema::Transaction tx(db_);
    std::vector<std::int64_t> created;
    for (std::size_t i = 0; i < streams_.size(); ++i) {
      StreamState& st = streams_[i];
      if (st.batch.empty()) continue;
      if (!st.id) {
        st.id = store_.add_stream(mission_.id, config_.streams[i].spec(options_.source_label));
        created.push_back(static_cast<std::int64_t>(i));
      }
      store_.append(*st.id, st.batch);
    }
    for (GapRecord gap : pending_gaps_) {
      gap.stream_id = streams_[static_cast<std::size_t>(*gap.stream_id)].id;
      store_.add_gap(mission_.id, gap);
    }
    try {
      tx.commit();
    } catch (...) {
      for (auto i : created) streams_[static_cast<std::size_t>(i)].id.reset();
      throw;
    }
  } catch (const Error& e) {
    // Keep the batch and retry at the next deadline: a busy database must not lose what was
    // received. The status line shows the reason. A storage that refuses writes (full disk,
    // read-only, I/O error) ends the recording instead (run() says so): retrying would only
    // grow the batch in memory while the user is not told.
    const auto* db_error = dynamic_cast<const schema::DatabaseError*>(&e);
    if (db_error && db_error->is_storage()) storage_error_ = e.what();
    ++failed_commits_;
    commit_error_ = e.what();
    last_commit_ = Clock::now();
    first_pending_ = Clock::now();
    return;
  }
  for (StreamState& st : streams_) {
    st.summary.samples += static_cast<std::int64_t>(st.batch.size());
    st.batch.clear();
  }
  pending_gaps_.clear();
  pending_ = 0;
  first_pending_.reset();
  last_commit_ = Clock::now();
  commit_error_.clear();
  ++commits_;
}

void Recorder::emit_status(bool final_line) {
  if (!options_.on_status || options_.status_format == StatusFormat::None) return;
  const auto now = Clock::now();
  const double interval = std::max(1e-3, seconds_between(last_status_, now));
  last_status_ = now;
  SourceCounters input;
  std::string problem;
  for (const auto& s : sources_) {
    input += s->counters();
    if (!s->last_problem().empty()) problem = s->last_problem();
  }
  std::int64_t drops = 0, lost = 0;
  for (const auto& st : streams_) {
    drops += st.summary.drops;
    lost += st.summary.lost;
  }
  const double since_commit = commits_ ? seconds_between(last_commit_, now) : -1;
  if (options_.status_format == StatusFormat::Json) {
    nlohmann::json j;
    j["status"] = final_line ? "closed" : "recording";
    j["mission"] = mission_.meta.name;
    j["elapsed_s"] = seconds_between(started_, now);
    nlohmann::json streams = nlohmann::json::object();
    for (const auto& st : streams_) {
      streams[st.summary.name] = {
          {"samples", st.received},
          {"committed", st.summary.samples},
          {"rate_hz", static_cast<double>(st.received - st.received_at_status) / interval},
          {"drops", st.summary.drops},
          {"lost", st.summary.lost},
          {"late", st.summary.late}};
    }
    j["streams"] = streams;
    j["drops"] = drops;
    j["lost"] = lost;
    j["bad"] = {{"total", input.bad()},
                {"malformed", input.malformed},
                {"bad_checksum", input.bad_checksum},
                {"unknown_stream", input.unknown_stream},
                {"unknown_channel", input.unknown_channel},
                {"missing_time", input.missing_time},
                {"oversized", input.oversized}};
    j["commits"] = commits_;
    j["last_commit_s"] = since_commit >= 0 ? nlohmann::json(since_commit) : nullptr;
    if (!commit_error_.empty()) j["commit_error"] = commit_error_;
    if (!problem.empty()) j["last_problem"] = problem;
    options_.on_status(j.dump());
  } else {
    std::string line = std::string(final_line ? "closed" : "recording") + " '" +
                       mission_.meta.name + "' " + format_fixed(seconds_between(started_, now), 1) +
                       " s:";
    for (const auto& st : streams_) {
      line += " " + st.summary.name + " " + std::to_string(st.received);
      if (!final_line) {
        line +=
            " (" +
            format_fixed(static_cast<double>(st.received - st.received_at_status) / interval, 1) +
            "/s)";
      }
    }
    line += "; drops " + std::to_string(drops) + " (lost " + std::to_string(lost) + ")";
    line += "; bad " + std::to_string(input.bad());
    if (input.bad() > 0) {
      line += " (malformed " + std::to_string(input.malformed);
      if (input.bad_checksum > 0) line += ", checksum " + std::to_string(input.bad_checksum);
      line += ", unknown " + std::to_string(input.unknown_stream + input.unknown_channel) +
              ", no t " + std::to_string(input.missing_time) + ", oversized " +
              std::to_string(input.oversized) + ")";
    }
    line += "; last commit " +
            (since_commit >= 0 ? format_fixed(since_commit, 2) + " s ago" : std::string("none"));
    if (!commit_error_.empty()) line += "; COMMIT FAILED, retrying: " + commit_error_;
    options_.on_status(line);
  }
  for (auto& st : streams_) st.received_at_status = st.received;
}

RecorderSummary Recorder::run(int stop_fd, const std::function<std::string()>& stop_reason) {
  if (ran_) throw Error("Recorder::run() may be called once");
  ran_ = true;
  started_ = last_commit_ = last_status_ = Clock::now();
  std::vector<bool> ended(sources_.size(), false);
  std::vector<pollfd> fds;
  std::vector<std::size_t> fd_source;  // source index of fds[i]; npos for the stop descriptor
  constexpr std::size_t kStop = static_cast<std::size_t>(-1);
  std::string reason;

  auto read_source = [&](std::size_t i) {
    if (ended[i]) return;
    if (sources_[i]->read(*this) == ReadStatus::Ended) ended[i] = true;
  };

  while (true) {
    const auto now = Clock::now();
    // The wait ends at whichever comes first: the commit deadline of the oldest pending
    // sample, the next status line, or a source's own deadline.
    auto wake = last_status_ + options_.status_interval;
    if (first_pending_) wake = std::min(wake, *first_pending_ + options_.commit_interval);
    fds.clear();
    fd_source.clear();
    if (stop_fd >= 0) {
      fds.push_back({stop_fd, POLLIN, 0});
      fd_source.push_back(kStop);
    }
    std::int64_t now_real = unix_now_ns();
    for (std::size_t i = 0; i < sources_.size(); ++i) {
      if (ended[i]) continue;
      if (sources_[i]->fd() >= 0) {
        fds.push_back({sources_[i]->fd(), POLLIN, 0});
        fd_source.push_back(i);
      }
      if (auto d = sources_[i]->deadline_ns()) {
        wake = std::min(wake,
                        now + std::chrono::nanoseconds(std::max<std::int64_t>(0, *d - now_real)));
      }
    }
    const auto wait_ms =
        std::chrono::ceil<std::chrono::milliseconds>(std::max(wake - now, Clock::duration(0)));
    int rc = ::poll(fds.data(), fds.size(), static_cast<int>(wait_ms.count()));
    if (rc < 0 && errno != EINTR) {
      throw Error(std::string("poll failed while recording: ") + std::strerror(errno));
    }
    bool stop = false;
    for (std::size_t k = 0; rc > 0 && k < fds.size(); ++k) {
      if (!fds[k].revents) continue;
      if (fd_source[k] == kStop) {
        stop = true;
        continue;
      }
      const std::size_t i = fd_source[k];
      if (fds[k].revents & POLLNVAL) {
        ended[i] = true;
        continue;
      }
      read_source(i);
    }
    now_real = unix_now_ns();
    for (std::size_t i = 0; i < sources_.size(); ++i) {
      auto d = sources_[i]->deadline_ns();
      if (!ended[i] && d && *d <= now_real) read_source(i);
    }
    const auto after = Clock::now();
    if (pending_ >= static_cast<std::int64_t>(options_.commit_samples) ||
        (first_pending_ && after - *first_pending_ >= options_.commit_interval)) {
      commit_pending();
    }
    if (after - last_status_ >= options_.status_interval) emit_status(false);
    if (!storage_error_.empty()) break;
    if (stop) {
      reason = stop_reason ? stop_reason() : std::string("stop requested");
      break;
    }
    if (!sources_.empty() && std::all_of(ended.begin(), ended.end(), [](bool e) { return e; })) {
      reason = "end of input";
      break;
    }
  }

  // Take what the sources already hold (datagrams queued before the signal), bounded so that a
  // flood cannot delay the close indefinitely.
  for (int round = 0; round < 64; ++round) {
    fds.clear();
    fd_source.clear();
    for (std::size_t i = 0; i < sources_.size(); ++i) {
      if (!ended[i] && sources_[i]->fd() >= 0) {
        fds.push_back({sources_[i]->fd(), POLLIN, 0});
        fd_source.push_back(i);
      }
    }
    if (fds.empty() || ::poll(fds.data(), fds.size(), 0) <= 0) break;
    for (std::size_t k = 0; k < fds.size(); ++k) {
      if (fds[k].revents & POLLNVAL) {
        ended[fd_source[k]] = true;
      } else if (fds[k].revents) {
        read_source(fd_source[k]);
      }
    }
  }
  if (!storage_error_.empty()) {
    const std::int64_t committed = [&] {
      std::int64_t n = 0;
      for (const auto& st : streams_) n += st.summary.samples;
      return n;
    }();
    lock_.reset();
    throw Error("recording stopped: the database cannot be written (" + storage_error_ + "); the " +
                std::to_string(committed) + " samples committed before stay readable, the last " +
                std::to_string(pending_) +
                " received were not stored; the mission stays 'recording' until `anemone check "
                "--recover` (after freeing space or making the storage writable)");
  }
  commit_pending();
  if (pending_ > 0) {
    // The last retry failed too: one more attempt after the busy timeout, then give up loudly.
    commit_pending();
  }
  RecorderSummary summary;
  summary.mission = mission_.meta.name;
  summary.stop_reason = reason;
  for (const auto& s : sources_) summary.input += s->counters();
  for (const auto& st : streams_) summary.streams.push_back(st.summary);
  summary.commits = commits_;
  summary.failed_commits = failed_commits_;
  summary.duration_s = seconds_between(started_, Clock::now());
  if (pending_ > 0) {
    summary.state = MissionState::Recording;
    throw Error("could not commit the last " + std::to_string(pending_) + " samples (" +
                commit_error_ + "); the mission stays 'recording' for `anemone check --recover`");
  }
  {
    schema::Transaction tx(db_);
    store_.set_state(mission_.id, MissionState::Closed);
    store_.add_event(mission_.id, "closed",
                     "recording closed (" + reason + "): " + std::to_string(summary.samples()) +
                         " samples, " + std::to_string(summary.input.bad()) + " bad inputs");
    tx.commit();
  }
  mission_.state = MissionState::Closed;
  summary.state = MissionState::Closed;
  lock_.reset();
  emit_status(true);
  return summary;
}

// ---- StopSignals ------------------------------------------------------------------------------

static_assert(sizeof(sigset_t) <= 128, "StopSignals keeps the old mask in 128 bytes");

StopSignals::StopSignals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  sigset_t old;
  if (::pthread_sigmask(SIG_BLOCK, &set, &old) != 0) throw Error("cannot block signals");
  std::memcpy(old_mask_, &old, sizeof old);
  fd_ = ::signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK);
  if (fd_ < 0) {
    ::pthread_sigmask(SIG_SETMASK, &old, nullptr);
    throw Error(std::string("cannot create a signalfd: ") + std::strerror(errno));
  }
}

StopSignals::~StopSignals() {
  if (fd_ >= 0) ::close(fd_);
  sigset_t old;
  std::memcpy(&old, old_mask_, sizeof old);
  ::pthread_sigmask(SIG_SETMASK, &old, nullptr);
}

std::string StopSignals::take() {
  signalfd_siginfo info{};
  if (::read(fd_, &info, sizeof info) != static_cast<ssize_t>(sizeof info)) return "";
  switch (info.ssi_signo) {
    case SIGINT:
      return "signal SIGINT";
    case SIGTERM:
      return "signal SIGTERM";
    case SIGHUP:
      return "signal SIGHUP";
    default:
      return "signal " + std::to_string(info.ssi_signo);
  }
}

}  // namespace anemone::logger
