// CSV export (export.hpp). Numbers go through format_double only: no iostream formatting of
// doubles, so a locale set by another library cannot turn decimal points into commas.
#include "anemone/logger/export.hpp"

#include <algorithm>
#include <cerrno>
#include <iostream>
#include <numeric>

#include "anemone/logger/timeline.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/schema/output_file.hpp"

namespace anemone::logger {

std::string csv_field(std::string_view text) {
  if (text.find_first_of(",\"\r\n") == std::string_view::npos) return std::string(text);
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::int64_t write_dataset_csv(const Dataset& dataset, std::ostream& out) {
  std::string line = "segment,time_s";
  for (const auto& c : dataset.channels) line += "," + csv_field(c.name);
  out << line << '\n';
  std::int64_t rows = 0;
  for (std::size_t s = 0; s < dataset.segments.size(); ++s) {
    const Segment& seg = dataset.segments[s];
    if (seg.data.cols() != static_cast<Eigen::Index>(dataset.channels.size())) {
      throw Error("dataset " + dataset.hash.substr(0, 12) + " has no values loaded to export");
    }
    const std::string segment = std::to_string(s);
    for (Eigen::Index r = 0; r < seg.data.rows(); ++r) {
      line = segment;
      line += ',';
      line += format_double(grid_time_s(seg.start_s, dataset.rate_hz, r));
      for (Eigen::Index c = 0; c < seg.data.cols(); ++c) {
        line += ',';
        line += format_double(seg.data(r, c));
      }
      out << line << '\n';
      ++rows;
    }
  }
  return rows;
}

std::int64_t write_raw_csv(MissionStore& store, const MissionInfo& mission, std::ostream& out) {
  const auto streams = store.streams(mission.id);
  const Timeline timeline = mission_timeline(store, mission);
  // Column layout: every channel of every stream, stream-qualified where names collide.
  std::vector<std::size_t> first_column(streams.size());
  std::vector<std::string> names;
  std::vector<std::string> plain;
  for (const auto& s : streams) {
    for (const auto& c : s.spec.channels) plain.push_back(c.name);
  }
  std::string header = "segment,time_s";
  for (std::size_t i = 0; i < streams.size(); ++i) {
    first_column[i] = names.size();
    for (const auto& c : streams[i].spec.channels) {
      const bool shared = std::count(plain.begin(), plain.end(), c.name) > 1;
      names.push_back(shared ? streams[i].spec.name + "." + c.name : c.name);
      header += "," + csv_field(names.back());
    }
  }
  out << header << '\n';

  std::vector<SampleBatch> batches;
  struct Row {
    std::int64_t t;
    std::size_t stream;
    std::size_t row;
  };
  std::vector<Row> rows;
  for (std::size_t i = 0; i < streams.size(); ++i) {
    batches.push_back(store.read(streams[i].id));
    for (std::size_t r = 0; r < batches.back().size(); ++r) {
      rows.push_back({batches.back().recv_ns[r], i, r});
    }
  }
  // Rows were appended stream by stream in stored order, so a stable sort keeps the tie order.
  std::stable_sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.t < b.t; });
  const std::string nan = format_double(std::numeric_limits<double>::quiet_NaN());
  std::vector<std::string> cells(names.size());
  std::string line;
  for (const Row& row : rows) {
    std::fill(cells.begin(), cells.end(), nan);
    const SampleBatch& b = batches[row.stream];
    for (std::size_t c = 0; c < b.channels; ++c) {
      cells[first_column[row.stream] + c] = format_double(b.value(row.row, c));
    }
    // On a replay's source timeline a row is at its source time, or (no source time) at its
    // receive time placed by the timeline's fit; NaN when that cannot be placed.
    std::optional<std::int64_t> at = row.t;
    if (timeline.clock == Clock::Source) {
      at = b.src_ns.empty() ? timeline.from_receive(row.t) : b.src_ns[row.row];
    }
    line = ",";
    line += at ? format_double(timeline.seconds(*at))
               : format_double(std::numeric_limits<double>::quiet_NaN());
    for (const auto& cell : cells) {
      line += ',';
      line += cell;
    }
    out << line << '\n';
  }
  return static_cast<std::int64_t>(rows.size());
}

std::int64_t write_output(const std::filesystem::path& path,
                          const std::function<std::int64_t(std::ostream&)>& write) {
  if (path == "-") {
    errno = 0;  // what a failing write sets (ENOSPC, EPIPE, EBADF) is the reason given
    const std::int64_t n = write(std::cout);
    schema::flush_standard_output();
    return n;
  }
  std::int64_t n = 0;
  schema::replace_file(path, [&](std::ostream& out) { n = write(out); });
  return n;
}

}  // namespace anemone::logger
