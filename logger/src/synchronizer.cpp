// The synchronizer: a mission's raw streams resampled onto one grid (docs/sync.md).
//
// Invariants the code below keeps:
// - Every time is int64 nanoseconds on the mission's timeline clock (timeline.hpp: the receive
//   clock, or a replay's source clock) after clock choice and offset; grid point k is
//   origin + round(k * 1e9 / rate) and its mission time is k / rate, so the grid is a pure
//   function of (origin, rate) and never accumulates rounding.
// - A grid point is produced only where every used channel has a reading at or before it and one
//   at or after it, with no hole longer than max_gap between them: nothing is invented across a
//   gap or beyond a stream's data.
// - The content hash covers the canonical settings (sorted-key JSON) and the segment bytes, so
//   the same raw data and settings give the same hash.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <numeric>
#include <tuple>

#include <nlohmann/json.hpp>

#include "anemone/logger/dataset.hpp"
#include "anemone/logger/hash.hpp"
#include "anemone/logger/timeline.hpp"
#include "anemone/schema/clock.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::logger {
namespace {

constexpr double kNsPerSecond = 1e9;
// A bound on the grid, so that a typo in --rate fails with a message instead of exhausting memory.
constexpr std::int64_t kMaxGridPoints = 200'000'000;
// SQLite's largest string or BLOB by default (SQLITE_MAX_LENGTH): one segment's values.
constexpr std::int64_t kMaxSegmentBytes = 1'000'000'000;
// Times are int64 nanoseconds: gaps and offsets beyond kMaxClockSeconds cannot be held, and a
// grid finer than 1 ns would repeat its points (and spin the grid search).
constexpr double kMaxRateHz = 1e9;
// Every grid time is origin + (its distance from the origin): both within this bound, the sum
// stays within int64.
constexpr std::int64_t kMaxFromOrigin = 4'600'000'000'000'000'000;
// Quantile of (receive - source) taken as a source-clock stream's offset (see its use).
constexpr double kOffsetQuantile = 0.05;

double seconds(std::int64_t ns) { return static_cast<double>(ns) / kNsPerSecond; }

// The readings of one channel on the chosen clock: sorted, unique times, finite values.
struct Series {
  std::vector<std::int64_t> t;
  std::vector<double> v;
};

// Closed interval [a, b] of times where a channel has data with no hole longer than max_gap.
struct Interval {
  std::int64_t a = 0;
  std::int64_t b = 0;
};

struct UsedChannel {
  std::size_t stream = 0;    // index into the used streams
  std::size_t position = 0;  // column in the stream's rows
  ChannelSpec spec;
  std::string name;  // name in the dataset (stream-qualified when two streams share a name)
  Series series;
  std::vector<Interval> covered;
};

struct UsedStream {
  StreamInfo info;
  Clock clock = Clock::Receive;
  std::int64_t offset_ns = 0;
  bool estimated = false;
  bool given = false;
};

class Grid {
 public:
  Grid(std::int64_t origin, double rate) : origin_(origin), rate_(rate) {}
  std::int64_t ns(std::int64_t k) const {
    return origin_ + std::llround(static_cast<double>(k) * kNsPerSecond / rate_);
  }
  // Smallest k with ns(k) >= t.
  std::int64_t first_at_or_after(std::int64_t t) const {
    auto k = static_cast<std::int64_t>(std::ceil(seconds(t - origin_) * rate_));
    while (ns(k - 1) >= t) --k;
    while (ns(k) < t) ++k;
    return k;
  }
  // Largest k with ns(k) <= t.
  std::int64_t last_at_or_before(std::int64_t t) const {
    auto k = static_cast<std::int64_t>(std::floor(seconds(t - origin_) * rate_));
    while (ns(k + 1) <= t) ++k;
    while (ns(k) > t) --k;
    return k;
  }

 private:
  std::int64_t origin_;
  double rate_;
};

// Period of an angle channel in its unit: 2 pi for radians, 360 otherwise (degrees, the
// project's convention for headings).
double angle_period(const std::string& unit) {
  return (unit == "rad" || unit == "radian" || unit == "radians") ? 2.0 * std::numbers::pi : 360.0;
}

// Unwraps in place: each value gets the multiple of the period that puts its step from the
// previous unwrapped value in (-period/2, period/2]. Values stay v + n * period exactly (n an
// integer), so an unwrapped value differs from the raw one by whole turns only.
void unwrap(std::vector<double>& v, double period) {
  double turns = 0.0;
  for (std::size_t i = 1; i < v.size(); ++i) {
    double step = (v[i] + turns * period) - v[i - 1];
    turns -= std::ceil((step - period / 2.0) / period);
    v[i] += turns * period;
  }
}

// Intersection of two sorted lists of disjoint closed intervals.
std::vector<Interval> intersect(const std::vector<Interval>& x, const std::vector<Interval>& y) {
  std::vector<Interval> out;
  std::size_t i = 0;
  std::size_t j = 0;
  while (i < x.size() && j < y.size()) {
    std::int64_t a = std::max(x[i].a, y[j].a);
    std::int64_t b = std::min(x[i].b, y[j].b);
    if (a <= b) out.push_back({a, b});
    if (x[i].b < y[j].b) {
      ++i;
    } else {
      ++j;
    }
  }
  return out;
}

// Value of a channel at grid time g, with g inside one of its covered intervals. `j` is a cursor
// that only moves forward, for grid times visited in increasing order.
double value_at(const Series& s, std::size_t& j, std::int64_t g, bool hold) {
  while (j + 1 < s.t.size() && s.t[j + 1] <= g) ++j;
  // Now t[j] <= g and (j is last or t[j + 1] > g).
  if (hold || s.t[j] == g || j + 1 == s.t.size()) return s.v[j];
  const double w = static_cast<double>(g - s.t[j]) / static_cast<double>(s.t[j + 1] - s.t[j]);
  return s.v[j] + w * (s.v[j + 1] - s.v[j]);
}

// Savitzky-Golay first derivative of a local quadratic (or linear: the same coefficients) fit,
// centred: d_k = sum_{j=-m..m} j y_{k+j} / (h sum_{j=-m..m} j^2). Near the ends the half-width
// shrinks to what the segment holds on both sides; the end points use a one-sided difference.
Eigen::VectorXd sg_derivative(const Eigen::VectorXd& y, double h, std::int64_t m) {
  const auto n = static_cast<std::int64_t>(y.size());
  Eigen::VectorXd d(n);
  for (std::int64_t k = 0; k < n; ++k) {
    std::int64_t w = std::min({m, k, n - 1 - k});
    if (w == 0) {
      d[k] = k == 0 ? (y[1] - y[0]) / h : (y[n - 1] - y[n - 2]) / h;
      continue;
    }
    double num = 0.0;
    for (std::int64_t j = 1; j <= w; ++j) num += static_cast<double>(j) * (y[k + j] - y[k - j]);
    const double den = static_cast<double>(w * (w + 1) * (2 * w + 1)) / 3.0;
    d[k] = num / (h * den);
  }
  return d;
}

std::int64_t derive_half_width(const SyncOptions& o) {
  return std::max<std::int64_t>(1, std::llround(o.derive_window_s * o.rate_hz / 2.0));
}

std::string describe_derivative(const SyncOptions& o) {
  const std::int64_t m = derive_half_width(o);
  return "Savitzky-Golay first derivative (centred local quadratic fit) over " +
         std::to_string(2 * m + 1) + " grid points (half-width m = " + std::to_string(m) + ", " +
         format_fixed(2.0 * static_cast<double>(m) / o.rate_hz, 3) +
         " s): d_k = sum_{j=-m..m} j y_(k+j) / (h sum j^2), h = 1/rate; the window shrinks "
         "symmetrically near a segment's ends, the first and last point use a one-sided "
         "difference; never across segment boundaries";
}

// The value at rank round(q (n - 1)) of the sorted values (n > 0).
std::int64_t quantile_ns(std::vector<std::int64_t> d, double q) {
  std::sort(d.begin(), d.end());
  auto i = static_cast<std::size_t>(std::llround(q * static_cast<double>(d.size() - 1)));
  return d[i];
}

std::string list_names(const std::vector<StreamInfo>& streams) {
  std::string out;
  for (const auto& s : streams) {
    for (const auto& c : s.spec.channels) {
      if (!out.empty()) out += ", ";
      out += s.spec.name + "." + c.name;
    }
  }
  return out;
}

// What every stage reads: the mission, its options and timeline, and its stored streams.
struct SyncInput {
  const MissionInfo& mission;
  const SyncOptions& options;
  Timeline timeline;
  bool replay = false;      // the grid lives on the vehicle's source clock
  std::int64_t origin = 0;  // the timeline's origin, ns
  std::vector<StreamInfo> streams;
};

// (used stream index, hole start, hole end) -> the channels with that hole. Names stay data: a
// stream may be called anything, so the key never joins them into text.
using Holes =
    std::map<std::tuple<std::size_t, std::int64_t, std::int64_t>, std::vector<std::string>>;

const StreamInfo& find_stream(const SyncInput& in, const std::string& name) {
  for (const auto& s : in.streams) {
    if (s.spec.name == name) return s;
  }
  std::string names;
  for (const auto& s : in.streams) names += (names.empty() ? "" : ", ") + s.spec.name;
  throw Error("mission '" + in.mission.meta.name + "' has no stream '" + name +
              "' (streams: " + names + ")");
}

// Every stream named by a --clock or --offset exists, and a source clock has source times.
void check_stream_options(const SyncInput& in) {
  for (const auto& [name, clock] : in.options.clocks) {
    const StreamInfo& s = find_stream(in, name);
    if (clock == Clock::Source && !s.spec.has_source_time) {
      // NOLINTBEGIN(performance-inefficient-string-concatenation): error message, built once
      throw Error("stream '" + name + "' has no source time; use --clock " + name + "=receive");
      // NOLINTEND(performance-inefficient-string-concatenation)
    }
  }
  for (const auto& entry : in.options.offsets_s) find_stream(in, entry.first);
}

// Which (stream, channel) pairs: the requested names ("channel" or "stream.channel"), in the
// order given, or every channel of every stream in stored order; as (index in in.streams,
// position).
std::vector<std::pair<std::size_t, std::size_t>> pick_channels(const SyncInput& in) {
  const auto& all_streams = in.streams;
  std::vector<std::pair<std::size_t, std::size_t>> picks;
  if (in.options.channels.empty()) {
    for (std::size_t s = 0; s < all_streams.size(); ++s) {
      for (std::size_t c = 0; c < all_streams[s].spec.channels.size(); ++c) picks.push_back({s, c});
    }
  } else {
    for (const std::string& wanted : in.options.channels) {
      std::vector<std::pair<std::size_t, std::size_t>> found;
      for (std::size_t s = 0; s < all_streams.size(); ++s) {
        const auto& spec = all_streams[s].spec;
        for (std::size_t c = 0; c < spec.channels.size(); ++c) {
          if (wanted == spec.channels[c].name ||
              wanted == spec.name + "." + spec.channels[c].name) {
            found.push_back({s, c});
          }
        }
      }
      if (found.empty()) {
        throw Error("mission '" + in.mission.meta.name + "' has no channel '" + wanted +
                    "' (channels: " + list_names(all_streams) + ")");
      }
      if (found.size() > 1) {
        throw Error("channel name '" + wanted + "' is ambiguous; name it as STREAM.CHANNEL (" +
                    list_names(all_streams) + ")");
      }
      if (std::find(picks.begin(), picks.end(), found[0]) != picks.end()) {
        throw Error("channel '" + wanted + "' is requested twice");
      }
      picks.push_back(found[0]);
    }
  }
  if (picks.empty()) throw Error("mission '" + in.mission.meta.name + "' has no channels");
  return picks;
}

// The used streams, in stored order, with their clock; used_index[s] is stream s's index among
// them (SIZE_MAX: unused).
std::vector<UsedStream> use_streams(const SyncInput& in,
                                    const std::vector<std::pair<std::size_t, std::size_t>>& picks,
                                    std::vector<std::size_t>& used_index) {
  std::vector<UsedStream> used;
  used_index.assign(in.streams.size(), SIZE_MAX);
  for (std::size_t s = 0; s < in.streams.size(); ++s) {
    bool any = std::any_of(picks.begin(), picks.end(), [&](const auto& p) { return p.first == s; });
    if (!any) continue;
    UsedStream u;
    u.info = in.streams[s];
    auto clock = in.options.clocks.find(u.info.spec.name);
    // The generic default rule: a stream that carries source times is placed by them (when the
    // reading was made, not when it arrived), mapped onto the receive clock by an offset.
    u.clock = clock != in.options.clocks.end()
                  ? clock->second
                  : (u.info.spec.has_source_time ? Clock::Source : Clock::Receive);
    used_index[s] = used.size();
    used.push_back(std::move(u));
  }
  return used;
}

// The dataset's channels: stream-qualified names where two used streams share a channel name.
std::vector<UsedChannel> name_channels(
    const SyncInput& in, const std::vector<std::pair<std::size_t, std::size_t>>& picks,
    const std::vector<std::size_t>& used_index) {
  std::vector<UsedChannel> channels;
  for (const auto& [s, c] : picks) {
    UsedChannel ch;
    ch.stream = used_index[s];
    ch.position = c;
    ch.spec = in.streams[s].spec.channels[c];
    std::size_t same = 0;
    for (const auto& [s2, c2] : picks) {
      same += in.streams[s2].spec.channels[c2].name == ch.spec.name ? 1 : 0;
    }
    ch.name = same > 1 ? in.streams[s].spec.name + "." + ch.spec.name : ch.spec.name;
    channels.push_back(std::move(ch));
  }
  return channels;
}

// The stream's offset onto the timeline (given, estimated or none) into `u`; returns the note
// that says which.
std::string place_offset(const SyncInput& in, UsedStream& u, const SampleBatch& batch) {
  const std::string& name = u.info.spec.name;
  const std::size_t n = batch.size();
  if (auto given = in.options.offsets_s.find(name); given != in.options.offsets_s.end()) {
    u.offset_ns = std::llround(given->second * kNsPerSecond);
    u.given = true;
    return "offset given";
  }
  if (in.replay) {
    // On a source timeline the source-timed streams share the vehicle's clock; receive times
    // are placed on it by the timeline's fit (mapped_times).
    return u.clock == Clock::Source ? "vehicle source clock (the mission's timeline), no offset"
                                    : "receive time placed on the vehicle's source clock by "
                                      "the timeline's fit";
  }
  if (u.clock != Clock::Source) return "receive clock, no offset";
  // Estimator: the 5th percentile of (receive - source) over every row, i.e. the lag of the
  // fastest deliveries. Receive - source is the clock offset plus a delivery delay that is
  // never negative; the least-delayed rows bound the offset (the minimum-delay filter of
  // clock synchronization), and taking the 5th percentile rather than the minimum keeps one
  // glitched stamp from setting it. The state is thus placed when it was measured, on the
  // receive clock the other streams share. Bursts of buffered rows (lags of seconds) only
  // raise the upper quantiles. Measured on the Tartan run in docs/sync.md.
  std::vector<std::int64_t> lag(n);
  for (std::size_t i = 0; i < n; ++i) lag[i] = batch.recv_ns[i] - batch.src_ns[i];
  u.offset_ns = quantile_ns(lag, kOffsetQuantile);
  u.estimated = true;
  return "offset = 5th percentile of (receive - source) over " + std::to_string(n) +
         " rows; receive - source: min " + format_fixed(seconds(quantile_ns(lag, 0.0)), 3) +
         " s, 5% " + format_fixed(seconds(u.offset_ns), 3) + " s, median " +
         format_fixed(seconds(quantile_ns(lag, 0.5)), 3) + " s, 95% " +
         format_fixed(seconds(quantile_ns(lag, 0.95)), 3) + " s, max " +
         format_fixed(seconds(quantile_ns(lag, 1.0)), 3) + " s";
}

// Every row's time on the timeline: its clock's time plus the offset (a replay's receive times
// through the timeline's fit). Error when a time leaves what the grid can hold.
std::vector<std::int64_t> mapped_times(const SyncInput& in, const UsedStream& u,
                                       const SampleBatch& batch) {
  const std::string& name = u.info.spec.name;
  const std::size_t n = batch.size();
  const std::vector<std::int64_t>& base = u.clock == Clock::Source ? batch.src_ns : batch.recv_ns;
  std::vector<std::int64_t> t(n);
  auto shifted = [&](std::int64_t time) {
    std::int64_t out = 0;
    std::int64_t from_origin = 0;
    if (__builtin_add_overflow(time, u.offset_ns, &out) ||
        __builtin_sub_overflow(out, in.origin, &from_origin) || from_origin > kMaxFromOrigin ||
        from_origin < -kMaxFromOrigin) {
      throw Error("stream '" + name + "': a time plus the offset of " +
                  format_double(seconds(u.offset_ns)) +
                  " s lies more than 146 years from the mission's start, beyond what the "
                  "grid's nanosecond times can hold");
    }
    return out;
  };
  for (std::size_t i = 0; i < n; ++i) t[i] = shifted(base[i]);
  if (in.replay && u.clock == Clock::Receive) {
    for (std::size_t i = 0; i < n; ++i) {
      auto placed = in.timeline.from_receive(batch.recv_ns[i]);
      if (!placed) {
        throw Error("stream '" + name + "' is placed by its receive times, but this mission's " +
                    "receive clock did not advance (" + in.timeline.note +
                    "); only source-timed streams can be synchronized");
      }
      t[i] = shifted(*placed);
    }
  }
  return t;
}

// The rows in time order (a stable sort: rows sharing a time keep their stored order), of rows
// sharing a time the last stored (it supersedes the others); counts what it drops in `use`.
std::vector<std::size_t> ordered_rows(const std::vector<std::int64_t>& t,
                                      SyncReport::StreamUse& use) {
  const std::size_t n = t.size();
  std::int64_t running = t[0];
  for (std::size_t i = 1; i < n; ++i) {
    if (t[i] < running) ++use.out_of_order;
    running = std::max(running, t[i]);
  }
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t x, std::size_t y) { return t[x] < t[y]; });
  std::vector<std::size_t> rows;
  rows.reserve(n);
  for (std::size_t r = 0; r < n; ++r) {
    if (r + 1 < n && t[order[r + 1]] == t[order[r]]) {
      ++use.duplicates;
      continue;
    }
    rows.push_back(order[r]);
  }
  return rows;
}

// Reads used stream `si` and fills its channels' series and covered intervals (holes longer
// than max_gap into `holes`); returns what the report says of the stream.
SyncReport::StreamUse read_stream(MissionStore& store, const SyncInput& in, std::size_t si,
                                  UsedStream& u, std::vector<UsedChannel>& channels, Holes& holes) {
  const std::string& name = u.info.spec.name;
  SampleBatch batch = store.read(u.info.id);
  if (batch.empty()) {
    throw Error("stream '" + name + "' of mission '" + in.mission.meta.name + "' has no samples");
  }
  SyncReport::StreamUse use;
  use.stream = name;
  use.clock = u.clock;
  std::string notes = place_offset(in, u, batch);
  use.offset_s = seconds(u.offset_ns);
  use.offset_estimated = u.estimated;
  const std::vector<std::int64_t> t = mapped_times(in, u, batch);
  const std::vector<std::size_t> rows = ordered_rows(t, use);

  const auto max_gap_ns = std::llround(in.options.max_gap_s * kNsPerSecond);
  std::vector<char> row_used(rows.size(), 0);
  std::int64_t first = INT64_MAX;
  std::int64_t last = INT64_MIN;
  std::string non_finite;  // per channel, for the notes
  for (UsedChannel& ch : channels) {
    if (ch.stream != si) continue;
    std::int64_t nan = 0;
    std::int64_t inf = 0;
    for (std::size_t r = 0; r < rows.size(); ++r) {
      double v = batch.value(rows[r], ch.position);
      if (!std::isfinite(v)) {
        ++use.non_finite;
        ++(std::isnan(v) ? nan : inf);
        continue;
      }
      row_used[r] = 1;
      ch.series.t.push_back(t[rows[r]]);
      ch.series.v.push_back(v);
    }
    if (nan + inf > 0) {
      non_finite += std::string(non_finite.empty() ? "" : ", ") + ch.spec.name + " " +
                    std::to_string(nan + inf) + " of " + std::to_string(rows.size()) + " rows";
      if (inf > 0) non_finite += " (" + std::to_string(inf) + " infinite)";
    }
    if (ch.series.t.empty()) {
      throw Error("channel '" + ch.name + "' of stream '" + name + "' has no finite reading");
    }
    if (ch.spec.is_angle) unwrap(ch.series.v, angle_period(ch.spec.unit));
    // Covered intervals: split wherever consecutive readings are more than max_gap apart.
    const auto& ts = ch.series.t;
    std::int64_t a = ts.front();
    for (std::size_t i = 1; i < ts.size(); ++i) {
      if (ts[i] - ts[i - 1] > max_gap_ns) {
        ch.covered.push_back({a, ts[i - 1]});
        holes[{si, ts[i - 1], ts[i]}].push_back(ch.spec.name);
        a = ts[i];
      }
    }
    ch.covered.push_back({a, ts.back()});
    first = std::min(first, ts.front());
    last = std::max(last, ts.back());
  }
  const auto kept_rows = std::count(row_used.begin(), row_used.end(), 1);
  use.samples_used = kept_rows;
  use.samples_dropped = use.duplicates + static_cast<std::int64_t>(rows.size()) - kept_rows;
  use.first_s = seconds(first - in.origin);
  use.last_s = seconds(last - in.origin);
  if (use.duplicates) notes += "; " + std::to_string(use.duplicates) + " duplicate-time rows";
  if (use.out_of_order) notes += "; " + std::to_string(use.out_of_order) + " rows out of order";
  if (use.non_finite) {
    // Why: a stream row holds every channel of its stream, and NaN is how it stores a channel
    // the row did not carry (a sensor slower than its stream's rows, an empty field, a null).
    notes += "; " + std::to_string(use.non_finite) + " non-finite values (" + non_finite +
             ") skipped as \"no reading\" for their channel only: NaN is stored where a row "
             "did not carry the channel (a sensor slower than the stream's rows, an empty "
             "field, null), inf where a reading was out of range";
  }
  use.notes = notes;
  return use;
}

// Cuts, one per distinct hole of a stream, naming the channels when not all of them have it,
// in time order.
std::vector<SyncReport::Cut> collect_cuts(const Holes& holes,
                                          const std::vector<UsedChannel>& channels,
                                          const std::vector<UsedStream>& used,
                                          std::int64_t origin) {
  std::vector<SyncReport::Cut> cuts;
  for (const auto& [key, names] : holes) {
    const auto& [stream, a, b] = key;
    std::size_t in_stream = 0;
    for (const auto& ch : channels) in_stream += ch.stream == stream ? 1 : 0;
    SyncReport::Cut cut{seconds(a - origin), seconds(b - origin), used[stream].info.spec.name, {}};
    if (names.size() != in_stream) cut.channels = names;
    cuts.push_back(std::move(cut));
  }
  std::sort(cuts.begin(), cuts.end(), [](const auto& x, const auto& y) {
    return std::tie(x.start_s, x.end_s, x.stream) < std::tie(y.start_s, y.end_s, y.stream);
  });
  return cuts;
}

// Adds the derived rate channels ("<channel>_rate" of a channel in the dataset) to `ds`;
// returns (base column, derived column) pairs.
std::vector<std::pair<std::size_t, std::size_t>> add_derived_channels(Dataset& ds,
                                                                      const SyncOptions& options) {
  std::vector<std::pair<std::size_t, std::size_t>> derived;
  for (const std::string& d : options.derive) {
    const auto base_name = derived_rate_base(d);
    if (!base_name) throw Error("derived channel '" + d + "' must be named <channel>_rate");
    const std::string& base = *base_name;
    auto it = std::find_if(ds.channels.begin(), ds.channels.end(),
                           [&](const DatasetChannel& c) { return c.name == base; });
    if (it == ds.channels.end()) {
      // NOLINTBEGIN(performance-inefficient-string-concatenation): error message, built once
      throw Error("cannot derive '" + d + "': channel '" + base + "' is not in the dataset");
      // NOLINTEND(performance-inefficient-string-concatenation)
    }
    for (const auto& c : ds.channels) {
      if (c.name == d) throw Error("derived channel '" + d + "' is requested twice or exists");
    }
    const auto base_col = static_cast<std::size_t>(it - ds.channels.begin());
    DatasetChannel rate{d, "", it->role, it->unit.empty() ? "1/s" : it->unit + "/s", false, true};
    ds.channels.push_back(rate);
    derived.push_back({base_col, ds.channels.size() - 1});
  }
  return derived;
}

// The segments: grid points of each kept interval, a segment at least 2 points (shorter ones
// counted in the report); values by zero-order hold (controls) or linear interpolation, then
// the derived rates.
void fill_segments(Dataset& ds, SyncReport& report, const std::vector<Interval>& kept,
                   const Grid& grid, const std::vector<UsedChannel>& channels,
                   const std::vector<std::pair<std::size_t, std::size_t>>& derived,
                   const SyncOptions& options) {
  std::vector<std::size_t> cursor(channels.size(), 0);
  const std::int64_t m = derive_half_width(options);
  const double h = 1.0 / options.rate_hz;
  for (const Interval& iv : kept) {
    const std::int64_t k0 = grid.first_at_or_after(iv.a);
    const std::int64_t k1 = grid.last_at_or_before(iv.b);
    if (k1 < k0) continue;
    const std::int64_t rows = k1 - k0 + 1;
    if (rows < 2) {
      report.short_segment_points += rows;
      continue;
    }
    // A segment is stored as one SQLite value, at most kMaxSegmentBytes: said before the work.
    const auto columns = static_cast<std::int64_t>(ds.channels.size());
    if (rows > kMaxSegmentBytes / (8 * columns)) {
      throw Error("a segment of " + std::to_string(rows) + " points at " +
                  format_double(options.rate_hz) + " Hz with " + std::to_string(columns) +
                  " channels is " +
                  format_fixed(8.0 * static_cast<double>(rows * columns) / 1e9, 2) +
                  " GB, over the " + format_fixed(static_cast<double>(kMaxSegmentBytes) / 1e9, 0) +
                  " GB SQLite stores in one value: choose a lower --rate (or fewer channels)");
    }
    Segment seg;
    seg.start_s = static_cast<double>(k0) / options.rate_hz;
    seg.data.resize(rows, static_cast<Eigen::Index>(ds.channels.size()));
    for (std::int64_t r = 0; r < rows; ++r) {
      const std::int64_t g = grid.ns(k0 + r);
      for (std::size_t c = 0; c < channels.size(); ++c) {
        seg.data(r, static_cast<Eigen::Index>(c)) =
            value_at(channels[c].series, cursor[c], g, channels[c].spec.role == Role::Control);
      }
    }
    for (const auto& [b, d] : derived) {
      seg.data.col(static_cast<Eigen::Index>(d)) =
          sg_derivative(seg.data.col(static_cast<Eigen::Index>(b)), h, m);
    }
    report.grid_points_kept += rows;
    ds.segments.push_back(std::move(seg));
  }
}

// Canonical settings: sorted keys, resolved clocks and offsets, the channel list.
std::string settings_json(const SyncInput& in, const Dataset& ds,
                          const std::vector<UsedChannel>& channels,
                          const std::vector<UsedStream>& used, bool derived) {
  const SyncOptions& options = in.options;
  nlohmann::json cfg;
  cfg["format"] = 1;
  cfg["grid"] = "t_k = origin + k / rate_hz";
  cfg["origin_ns"] = in.origin;
  cfg["rate_hz"] = options.rate_hz;
  cfg["max_gap_s"] = options.max_gap_s;
  if (in.replay) {
    // Only on a source timeline, so that the settings (and hashes) of live missions are as they
    // always were.
    cfg["timeline"] = {{"clock", "source"}, {"receive_rate", *in.timeline.receive_rate}};
  }
  nlohmann::json streams = nlohmann::json::object();
  for (const UsedStream& u : used) {
    streams[u.info.spec.name] = {
        {"clock", std::string(to_string(u.clock))},
        {"offset_ns", u.offset_ns},
        {"offset",
         u.given ? "given" : (u.estimated ? "quantile 0.05 of (receive - source)" : "none")}};
  }
  cfg["streams"] = streams;
  nlohmann::json chans = nlohmann::json::array();
  for (std::size_t c = 0; c < ds.channels.size(); ++c) {
    const DatasetChannel& dc = ds.channels[c];
    nlohmann::json j = {
        {"name", dc.name}, {"stream", dc.stream},  {"role", std::string(to_string(dc.role))},
        {"unit", dc.unit}, {"angle", dc.is_angle}, {"derived", dc.derived}};
    if (c < channels.size()) {
      j["source_channel"] = channels[c].spec.name;
      j["method"] = channels[c].spec.role == Role::Control
                        ? "zero-order hold"
                        : (dc.is_angle ? "unwrap, linear" : "linear");
    } else {
      j["method"] = "savitzky-golay first derivative";
    }
    chans.push_back(j);
  }
  cfg["channels"] = chans;
  if (derived) {
    cfg["derive_window_s"] = options.derive_window_s;
    cfg["derive_half_width"] = derive_half_width(options);
  }
  return cfg.dump();
}

// Content hash: the settings, then each segment's grid start and row-major values.
std::string content_hash(const Dataset& ds, const Grid& grid) {
  Sha256 hasher;
  hasher.update(std::string_view("anemone-dataset-1\n"));
  hasher.update(ds.config_json);
  std::vector<double> row_major;
  for (const Segment& seg : ds.segments) {
    const std::int64_t head[2] = {grid.ns(ds.grid_index(seg)), seg.samples()};
    hasher.update(std::as_bytes(std::span<const std::int64_t>(head)));
    row_major.resize(static_cast<std::size_t>(seg.data.size()));
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        row_major.data(), seg.data.rows(), seg.data.cols()) = seg.data;
    hasher.update(std::as_bytes(std::span<const double>(row_major)));
  }
  return hasher.hex();
}

}  // namespace

std::string_view to_string(Clock clock) { return clock == Clock::Source ? "source" : "receive"; }

std::optional<std::string> derived_rate_base(std::string_view name) {
  constexpr std::string_view kSuffix = "_rate";
  if (name.size() <= kSuffix.size() || !name.ends_with(kSuffix)) return std::nullopt;
  return std::string(name.substr(0, name.size() - kSuffix.size()));
}

Clock parse_clock(std::string_view text) {
  if (text == "receive") return Clock::Receive;
  if (text == "source") return Clock::Source;
  throw Error("unknown clock '" + std::string(text) + "' (expected receive or source)");
}

void SyncOptions::validate() const {
  if (!std::isfinite(rate_hz) || rate_hz <= 0.0 || rate_hz > kMaxRateHz) {
    throw Error(
        "the rate must be a positive number of Hz up to 1e9 (grid times are whole "
        "nanoseconds), got " +
        format_double(rate_hz));
  }
  if (!std::isfinite(max_gap_s) || max_gap_s <= 0.0 || max_gap_s > kMaxClockSeconds) {
    throw Error(
        "the maximum gap must be a positive number of seconds up to 9.2e9 (times are "
        "nanoseconds in 64 bits), got " +
        format_double(max_gap_s));
  }
  if (!std::isfinite(derive_window_s) || derive_window_s <= 0.0 ||
      derive_window_s > kMaxClockSeconds) {
    throw Error("the derivative window must be a positive number of seconds up to 9.2e9, got " +
                format_double(derive_window_s));
  }
  for (const auto& [stream, offset] : offsets_s) {
    if (!std::isfinite(offset) || std::fabs(offset) > kMaxClockSeconds) {
      throw Error("the offset of stream '" + stream +
                  "' must be a finite number of seconds within +-9.2e9 (times are nanoseconds "
                  "in 64 bits), got " +
                  format_double(offset));
    }
  }
}

double SyncReport::coverage() const {
  return grid_points_total > 0
             ? static_cast<double>(grid_points_kept) / static_cast<double>(grid_points_total)
             : 0.0;
}

Dataset synchronize(MissionStore& store, const MissionInfo& mission, const SyncOptions& options) {
  options.validate();
  // One snapshot for the origin, the stream list and every stream's samples (WAL readers see a
  // fixed state from their first read); rolled back at the end, nothing is written.
  schema::Transaction snapshot(store.database(), schema::TransactionKind::Deferred);
  if (!store.origin_ns(mission.id)) {
    throw Error("mission '" + mission.meta.name + "' has no samples to synchronize");
  }
  // The grid lives on the mission's timeline: the receive clock, or, for a replay whose receive
  // clock did not run at the vehicle's rate, the vehicle's source clock (timeline.hpp).
  SyncInput in{mission, options, mission_timeline(store, mission), false, 0, {}};
  in.replay = in.timeline.clock == Clock::Source;
  in.origin = in.timeline.origin_ns;
  if (in.origin > kMaxFromOrigin || in.origin < -kMaxFromOrigin) {
    throw Error("the mission's start lies more than 146 years from 1970 (" +
                format_double(seconds(in.origin)) +
                " s): its times are not nanoseconds since 1970, which the grid needs");
  }
  in.streams = store.streams(mission.id);
  check_stream_options(in);

  const auto picks = pick_channels(in);
  std::vector<std::size_t> used_index;
  std::vector<UsedStream> used = use_streams(in, picks, used_index);
  std::vector<UsedChannel> channels = name_channels(in, picks, used_index);

  SyncReport report;
  Holes holes;
  for (std::size_t si = 0; si < used.size(); ++si)
    report.streams.push_back(read_stream(store, in, si, used[si], channels, holes));
  report.cuts = collect_cuts(holes, channels, used, in.origin);

  // The kept time set: the intersection of every channel's covered intervals.
  std::vector<Interval> kept = channels.front().covered;
  std::int64_t span_a = channels.front().series.t.front();
  std::int64_t span_b = channels.front().series.t.back();
  for (std::size_t i = 1; i < channels.size(); ++i) {
    kept = intersect(kept, channels[i].covered);
    span_a = std::min(span_a, channels[i].series.t.front());
    span_b = std::max(span_b, channels[i].series.t.back());
  }

  const Grid grid(in.origin, options.rate_hz);
  const double span_s = (static_cast<double>(span_b) - static_cast<double>(span_a)) / kNsPerSecond;
  auto too_many = [&](const std::string& points) {
    return Error("a grid at " + format_double(options.rate_hz) + " Hz over " +
                 format_fixed(span_s, 1) + " s has " + points + "; choose a lower --rate");
  };
  // Estimated in floating point first: the span of hostile times can exceed what int64 counts.
  if (!(span_s * options.rate_hz <= static_cast<double>(kMaxGridPoints))) {
    throw too_many("more than " + std::to_string(kMaxGridPoints) + " points");
  }
  report.grid_points_total = grid.last_at_or_before(span_b) - grid.first_at_or_after(span_a) + 1;
  if (report.grid_points_total > kMaxGridPoints) {
    throw too_many(std::to_string(report.grid_points_total) + " points (at most " +
                   std::to_string(kMaxGridPoints) + ")");
  }

  Dataset ds;
  ds.mission = mission.meta.name;
  ds.rate_hz = options.rate_hz;
  ds.origin_ns = in.origin;
  for (const UsedChannel& ch : channels) {
    ds.channels.push_back({ch.name, used[ch.stream].info.spec.name, ch.spec.role, ch.spec.unit,
                           ch.spec.is_angle, false});
  }
  const auto derived = add_derived_channels(ds, options);
  if (!derived.empty()) report.derivative_method = describe_derivative(options);
  fill_segments(ds, report, kept, grid, channels, derived, options);
  if (ds.segments.empty()) {
    throw Error("no segment is left: the used channels never overlap for 2 grid points at " +
                format_double(options.rate_hz) + " Hz without a gap longer than " +
                format_double(options.max_gap_s) + " s (" + std::to_string(report.cuts.size()) +
                " holes)");
  }
  ds.config_json = settings_json(in, ds, channels, used, !derived.empty());
  ds.hash = content_hash(ds, grid);
  report.timeline = in.timeline.clock;
  report.timeline_note = in.timeline.note;
  ds.report = std::move(report);
  return ds;
}

}  // namespace anemone::logger
