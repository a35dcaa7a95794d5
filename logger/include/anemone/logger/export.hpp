#pragma once
// CSV export of synchronized datasets and of raw samples (docs/sync.md, "Export").
//
// Both layouts have a `segment` column, a `time_s` column (seconds since the mission's origin),
// then one column per channel. Numbers are written with anemone::format_double, so every value
// reads back to the same double with parse_double (NaN as "nan"); the output does not depend on
// the locale. Names containing a comma, a quote or a line break are quoted as in RFC 4180.
// Lines end with "\n".
//
// Errors: anemone::Error (an unwritable file names the path). Threading: none; the functions
// only read the store and the dataset.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <ostream>
#include <string>
#include <string_view>

#include "anemone/logger/dataset.hpp"
#include "anemone/logger/store.hpp"

namespace anemone::logger {

// Writes the dataset: one row per grid point; `segment` is the 0-based segment index, `time_s`
// is grid_time_s (dataset.hpp: k / rate_hz from the segment's grid index), then the channels
// in the dataset's order (angles unwrapped, derived rates included). Returns the number of data
// rows written.
std::int64_t write_dataset_csv(const Dataset& dataset, std::ostream& out);

// Writes the mission's raw samples: one row per stored sample row of every stream, ordered by
// receive time (ties: streams in stored order, rows in stored order); `segment` is empty,
// `time_s` is the receive time minus MissionStore::origin_ns (on a replay's source timeline,
// timeline.hpp: the source time, or the receive time placed by the timeline's fit, minus the
// timeline's origin); the channel columns are every
// channel of every stream in stored order (named "stream.channel" where two streams share a
// name), NaN where the row's stream does not carry the channel or had no reading. Values are
// as stored (angles not unwrapped). Returns the number of data rows written.
std::int64_t write_raw_csv(MissionStore& store, const MissionInfo& mission, std::ostream& out);

// One CSV field: `text` as is, or in double quotes (quotes doubled, RFC 4180) when it holds a
// comma, a quote or a line break. The one CSV quoting rule of every CSV anemone writes.
std::string csv_field(std::string_view text);

// Replaces `path` atomically with what `write` writes (schema::replace_file: refused where
// schema::check_output_file() refuses, a FIFO or a device written in place), or writes to
// standard output when `path` is "-". Returns what `write` returned.
std::int64_t write_output(const std::filesystem::path& path,
                          const std::function<std::int64_t(std::ostream&)>& write);

}  // namespace anemone::logger
