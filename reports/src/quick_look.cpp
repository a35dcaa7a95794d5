#include "anemone/reports/quick_look.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>

#include "anemone/logger/timeline.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::reports {

Figure dataset_figure(const logger::Dataset& dataset, const std::vector<std::string>& channels) {
  std::vector<std::size_t> columns;
  if (channels.empty()) {
    for (std::size_t c = 0; c < dataset.channels.size(); ++c) columns.push_back(c);
  } else {
    for (const auto& name : channels) {
      std::size_t found = dataset.channels.size();
      for (std::size_t c = 0; c < dataset.channels.size(); ++c) {
        const auto& ch = dataset.channels[c];
        if (ch.name == name || ch.stream + "." + ch.name == name) found = c;
      }
      if (found == dataset.channels.size()) {
        std::string list;
        for (const auto& ch : dataset.channels) list += (list.empty() ? "" : ", ") + ch.name;
        // NOLINTBEGIN(performance-inefficient-string-concatenation): error message, built once
        throw Error("no channel '" + name + "' in dataset " + dataset.hash.substr(0, 12) +
                    " of mission '" + dataset.mission + "' (it has: " + list + ")");
        // NOLINTEND(performance-inefficient-string-concatenation)
      }
      columns.push_back(found);
    }
  }
  Figure figure;
  figure.id = "mission-" + dataset.mission;
  figure.caption = "Mission " + dataset.mission + ", dataset " + dataset.hash.substr(0, 12) +
                   " at " + format_double(dataset.rate_hz) +
                   " Hz: " + std::to_string(dataset.segments.size()) +
                   " segment(s) (a break in a line is a "
                   "gap or a segment cut), " +
                   std::to_string(dataset.samples()) + " samples.";
  figure.panel_height_pt = 110.0;
  for (std::size_t c : columns) {
    const auto& ch = dataset.channels[c];
    XYPlot plot;
    plot.x.label = "time";
    plot.x.unit = "s";
    plot.y.label = ch.name;
    plot.y.unit = ch.unit;
    for (std::size_t s = 0; s < dataset.segments.size(); ++s) {
      const auto& seg = dataset.segments[s];
      Series series;
      series.colour = ch.role == logger::Role::Control ? 1 : 0;
      series.dash = 0;  // solid: a break, not a change of style, marks a cut
      for (Eigen::Index k = 0; k < seg.data.rows(); ++k) {
        series.x.push_back(logger::grid_time_s(seg.start_s, dataset.rate_hz, k));
        series.y.push_back(seg.data(k, static_cast<Eigen::Index>(c)));
      }
      plot.series.push_back(std::move(series));
    }
    figure.panels.push_back(std::move(plot));
  }
  return figure;
}

}  // namespace anemone::reports

namespace anemone::reports {
namespace {

struct RawChannel {
  std::size_t stream = 0;  // index into the mission's streams
  std::size_t column = 0;  // channel index within its stream
};

// The recorded gaps that concern `stream_id` (its own and the mission-wide ones), as
// [start_ns, end_ns) ranges.
std::vector<std::pair<std::int64_t, std::int64_t>> gaps_of(
    const std::vector<logger::GapRecord>& gaps, std::int64_t stream_id) {
  std::vector<std::pair<std::int64_t, std::int64_t>> out;
  for (const auto& g : gaps) {
    if (!g.stream_id || *g.stream_id == stream_id) out.emplace_back(g.start_ns, g.end_ns);
  }
  return out;
}

}  // namespace

Figure raw_figure(logger::MissionStore& store, const logger::MissionInfo& mission,
                  const std::vector<std::string>& channels) {
  const auto streams = store.streams(mission.id);
  std::vector<RawChannel> picked;
  if (channels.empty()) {
    for (std::size_t s = 0; s < streams.size(); ++s) {
      for (std::size_t c = 0; c < streams[s].spec.channels.size(); ++c) picked.push_back({s, c});
    }
  } else {
    for (const auto& name : channels) {
      std::optional<RawChannel> found;
      for (std::size_t s = 0; s < streams.size(); ++s) {
        for (std::size_t c = 0; c < streams[s].spec.channels.size(); ++c) {
          const auto& ch = streams[s].spec.channels[c];
          if (ch.name == name || streams[s].spec.name + "." + ch.name == name) found = {s, c};
        }
      }
      if (!found) {
        std::string list;
        for (const auto& st : streams) {
          for (const auto& ch : st.spec.channels)
            list += (list.empty() ? "" : ", ") + st.spec.name + "." + ch.name;
        }
        // NOLINTBEGIN(performance-inefficient-string-concatenation): error message, built once
        throw Error("no channel '" + name + "' in the raw streams of mission '" +
                    mission.meta.name + "' (it has: " + list + ")");
        // NOLINTEND(performance-inefficient-string-concatenation)
      }
      picked.push_back(*found);
    }
  }
  if (!store.origin_ns(mission.id))
    throw Error("mission '" + mission.meta.name + "' has no stored samples");
  // The mission's timeline, as datasets use it: the receive clock of a live recording, the
  // vehicle's source clock for a replay faster than real time (logger/timeline.hpp).
  const logger::Timeline timeline = logger::mission_timeline(store, mission);
  const auto gaps = store.gaps(mission.id);

  // Each stream read once: its samples' mission times, and where its line breaks.
  struct Raw {
    logger::SampleBatch batch;
    std::vector<double> time_s;     // per sample, NaN when not placeable
    std::vector<std::size_t> cuts;  // sample indices that start a new run
  };
  std::map<std::size_t, Raw> raw;
  std::int64_t samples = 0;
  std::size_t holes = 0;
  std::size_t recorded = 0;
  for (const auto& p : picked) {
    if (raw.contains(p.stream)) continue;
    Raw r;
    r.batch = store.read(streams[p.stream].id);
    const bool by_source = timeline.clock == logger::Clock::Source &&
                           streams[p.stream].spec.has_source_time &&
                           r.batch.src_ns.size() == r.batch.size();
    for (std::size_t k = 0; k < r.batch.size(); ++k) {
      const std::optional<std::int64_t> ns = by_source
                                                 ? std::optional<std::int64_t>(r.batch.src_ns[k])
                                                 : timeline.from_receive(r.batch.recv_ns[k]);
      r.time_s.push_back(ns ? timeline.seconds(*ns) : std::numeric_limits<double>::quiet_NaN());
    }
    // A hole: more than 5 mean sample intervals of the stream between two samples (the mean,
    // not the median: receive times of a bursty link are mostly nearly equal).
    double first = std::numeric_limits<double>::quiet_NaN();
    double last = first;
    for (double t : r.time_s) {
      if (!std::isfinite(t)) continue;
      if (!std::isfinite(first)) first = t;
      last = t;
    }
    const double mean_step =
        r.batch.size() > 1 ? (last - first) / static_cast<double>(r.batch.size() - 1) : 0.0;
    const auto stream_gaps = gaps_of(gaps, streams[p.stream].id);
    for (std::size_t k = 1; k < r.batch.size(); ++k) {
      const std::int64_t a = r.batch.recv_ns[k - 1];
      const std::int64_t b = r.batch.recv_ns[k];
      const bool in_gap = std::any_of(stream_gaps.begin(), stream_gaps.end(), [&](const auto& g) {
        return g.first < b && g.second > a;  // the gap lies (partly) between the two samples
      });
      const double step = r.time_s[k] - r.time_s[k - 1];
      const bool hole = mean_step > 0.0 && std::isfinite(step) && step > 5.0 * mean_step;
      if (in_gap) ++recorded;
      if (hole && !in_gap) ++holes;
      if (in_gap || hole) r.cuts.push_back(k);
    }
    samples += static_cast<std::int64_t>(r.batch.size());
    raw[p.stream] = std::move(r);
  }

  Figure figure;
  figure.id = "mission-" + mission.meta.name + "-raw";
  figure.caption = "Mission " + mission.meta.name + ", raw samples as stored (no resampling) of " +
                   std::to_string(raw.size()) + " stream(s), " + std::to_string(samples) +
                   " samples, on the mission's " + std::string(logger::to_string(timeline.clock)) +
                   " clock from its start. Breaks in a line: " + std::to_string(recorded) +
                   " at recorded gaps, " + std::to_string(holes) +
                   " at holes longer than 5 mean sample intervals." +
                   (timeline.note.empty() ? "" : " " + timeline.note);
  figure.panel_height_pt = 120.0;
  for (const auto& p : picked) {
    const auto& stream = streams[p.stream];
    const auto& ch = stream.spec.channels[p.column];
    const Raw& r = raw[p.stream];
    XYPlot plot;
    plot.title = stream.spec.name + "." + ch.name;
    plot.x.label = "time";
    plot.x.unit = "s";
    plot.y.label = ch.name;
    plot.y.unit = ch.unit;
    Series series;
    series.colour = ch.role == logger::Role::Control ? 1 : 0;
    series.dash = 0;
    std::size_t next_cut = 0;
    for (std::size_t k = 0; k < r.batch.size(); ++k) {
      if (next_cut < r.cuts.size() && r.cuts[next_cut] == k) {
        // A NaN point breaks the line (figure.hpp).
        series.x.push_back(std::numeric_limits<double>::quiet_NaN());
        series.y.push_back(std::numeric_limits<double>::quiet_NaN());
        ++next_cut;
      }
      const double value = r.batch.value(k, p.column);
      // A missing reading (NaN) or an unplaceable time is left out, not a break: the line joins
      // its neighbours, only gaps and holes break it.
      if (!std::isfinite(value) || !std::isfinite(r.time_s[k])) continue;
      series.x.push_back(r.time_s[k]);
      series.y.push_back(value);
    }
    plot.series.push_back(std::move(series));
    figure.panels.push_back(std::move(plot));
  }
  return figure;
}

}  // namespace anemone::reports
