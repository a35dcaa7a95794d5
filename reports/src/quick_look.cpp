#include "anemone/reports/quick_look.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <optional>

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
        throw Error("no channel '" + name + "' in dataset " + dataset.hash.substr(0, 12) +
                    " of mission '" + dataset.mission + "' (it has: " + list + ")");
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
        throw Error("no channel '" + name + "' in the raw streams of mission '" +
                    mission.meta.name + "' (it has: " + list + ")");
      }
      picked.push_back(*found);
    }
  }
  const auto origin = store.origin_ns(mission.id);
  if (!origin) throw Error("mission '" + mission.meta.name + "' has no stored samples");
  const auto gaps = store.gaps(mission.id);

  // Each stream read once, split into runs at its gaps and holes.
  std::map<std::size_t, logger::SampleBatch> batches;
  std::map<std::size_t, std::vector<std::size_t>> breaks;  // sample indices starting a new run
  std::int64_t samples = 0;
  std::size_t holes = 0;
  std::size_t recorded = 0;
  for (const auto& p : picked) {
    if (batches.contains(p.stream)) continue;
    logger::SampleBatch batch = store.read(streams[p.stream].id);
    std::vector<std::int64_t> steps;
    for (std::size_t k = 1; k < batch.size(); ++k)
      steps.push_back(batch.recv_ns[k] - batch.recv_ns[k - 1]);
    std::int64_t median = 0;
    if (!steps.empty()) {
      std::vector<std::int64_t> sorted = steps;
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      median = sorted[sorted.size() / 2];
    }
    const auto stream_gaps = gaps_of(gaps, streams[p.stream].id);
    std::vector<std::size_t> cuts;
    for (std::size_t k = 1; k < batch.size(); ++k) {
      const std::int64_t a = batch.recv_ns[k - 1];
      const std::int64_t b = batch.recv_ns[k];
      const bool in_gap = std::any_of(stream_gaps.begin(), stream_gaps.end(), [&](const auto& g) {
        return g.first < b && g.second > a;  // the gap lies (partly) between the two samples
      });
      const bool hole = median > 0 && b - a > 5 * median;
      if (in_gap) ++recorded;
      if (hole && !in_gap) ++holes;
      if (in_gap || hole) cuts.push_back(k);
    }
    samples += static_cast<std::int64_t>(batch.size());
    breaks[p.stream] = std::move(cuts);
    batches[p.stream] = std::move(batch);
  }

  Figure figure;
  figure.id = "mission-" + mission.meta.name + "-raw";
  figure.caption =
      "Mission " + mission.meta.name + ", raw samples as stored (no resampling) of " +
      std::to_string(batches.size()) + " stream(s), " + std::to_string(samples) +
      " samples; time from the first stored sample. Breaks in a line: " + std::to_string(recorded) +
      " at recorded gaps, " + std::to_string(holes) +
      " at holes longer than 5 median sample intervals.";
  figure.panel_height_pt = 110.0;
  for (const auto& p : picked) {
    const auto& stream = streams[p.stream];
    const auto& ch = stream.spec.channels[p.column];
    const logger::SampleBatch& batch = batches[p.stream];
    XYPlot plot;
    plot.x.label = "time";
    plot.x.unit = "s";
    plot.y.label =
        picked.size() > 1 && streams.size() > 1 ? stream.spec.name + "." + ch.name : ch.name;
    plot.y.unit = ch.unit;
    Series series;
    series.colour = ch.role == logger::Role::Control ? 1 : 0;
    series.dash = 0;
    const auto& cuts = breaks[p.stream];
    std::size_t next_cut = 0;
    for (std::size_t k = 0; k < batch.size(); ++k) {
      if (next_cut < cuts.size() && cuts[next_cut] == k) {
        // A NaN point breaks the line (figure.hpp).
        series.x.push_back(std::numeric_limits<double>::quiet_NaN());
        series.y.push_back(std::numeric_limits<double>::quiet_NaN());
        ++next_cut;
      }
      series.x.push_back(static_cast<double>(batch.recv_ns[k] - *origin) * 1e-9);
      series.y.push_back(batch.value(k, p.column));
    }
    plot.series.push_back(std::move(series));
    figure.panels.push_back(std::move(plot));
  }
  return figure;
}

}  // namespace anemone::reports
