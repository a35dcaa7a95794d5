#include "anemone/logger/mapping.hpp"

#include <cmath>
#include <fstream>
#include <initializer_list>
#include <sstream>

#include "anemone/logger/toml_checker.hpp"
#include "anemone/schema/clock.hpp"
#include "anemone/schema/error.hpp"

namespace anemone::logger {
namespace {

// Mapping times are int64 nanoseconds (ns_from_seconds refuses what they cannot hold).
const std::string kBeyondClock =
    "must be within +-9.2e9 s (times are nanoseconds in 64 bits, about 292 years)";

// The mapping's checks: the shared ones (toml_checker.hpp) and its time columns.
class Checker : public TomlChecker {
 public:
  using TomlChecker::TomlChecker;

  TimeColumn time_column(const toml::table& t, std::string_view key,
                         const std::string& where) const {
    const std::string w = where + ", " + std::string(key);
    known_keys(t, w, {"column", "unit"});
    TimeColumn tc;
    tc.column = *string(t, "column", w, true);
    if (tc.column.empty()) fail(t.get("column"), w, "key 'column' must not be empty");
    std::string unit = *string(t, "unit", w, true);
    if (unit == "ns") {
      tc.unit = TimeUnit::Nanoseconds;
    } else if (unit == "us") {
      tc.unit = TimeUnit::Microseconds;
    } else if (unit == "ms") {
      tc.unit = TimeUnit::Milliseconds;
    } else if (unit == "s") {
      tc.unit = TimeUnit::Seconds;
    } else {
      fail(t.get("unit"), key_where(w, "unit"), "expected ns, us, ms or s, found \"" + unit + "\"");
    }
    return tc;
  }
};

ChannelMapping parse_channel(const Checker& c, const toml::table& t, const std::string& where) {
  ChannelMapping ch;
  ch.spec.name = *c.string(t, "name", where, true);
  if (ch.spec.name.empty()) c.fail(t.get("name"), where, "a channel name must not be empty");
  const std::string w = where + ", channel '" + ch.spec.name + "'";
  c.known_keys(t, w, {"name", "column", "unit", "role", "scale", "offset", "resolution", "angle"});
  ch.column = *c.string(t, "column", w, true);
  if (ch.column.empty()) c.fail(t.get("column"), w, "key 'column' must not be empty");
  ch.spec.unit = c.string(t, "unit", w, false).value_or("");
  std::string role = *c.string(t, "role", w, true);
  if (role == "control") {
    ch.spec.role = Role::Control;
  } else if (role == "state") {
    ch.spec.role = Role::State;
  } else if (role == "other") {
    ch.spec.role = Role::Other;
  } else {
    c.fail(t.get("role"), Checker::key_where(w, "role"),
           "expected control, state or other, found \"" + role + "\"");
  }
  ch.scale = c.number(t, "scale", w, false).value_or(1.0);
  if (ch.scale == 0.0) c.fail(t.get("scale"), Checker::key_where(w, "scale"), "must not be 0");
  ch.offset = c.number(t, "offset", w, false).value_or(0.0);
  ch.spec.resolution = c.number(t, "resolution", w, false);
  if (ch.spec.resolution && *ch.spec.resolution <= 0.0) {
    c.fail(t.get("resolution"), Checker::key_where(w, "resolution"), "expected a number > 0");
  }
  ch.spec.is_angle = c.boolean(t, "angle", w).value_or(false);
  return ch;
}

StreamMapping parse_stream(const Checker& c, const toml::table& t, std::size_t index) {
  StreamMapping s;
  const std::string at = "stream[" + std::to_string(index + 1) + "]";
  s.name = *c.string(t, "name", at, true);
  if (s.name.empty()) c.fail(t.get("name"), at, "a stream name must not be empty");
  const std::string w = "stream '" + s.name + "'";
  c.known_keys(t, w,
               {"name", "files", "receive_time", "source_time", "sequence", "row_time",
                "max_hole_s", "channel"});

  const toml::node* files = t.get("files");
  if (!files) c.fail(&t, w, "missing key 'files' (a glob or a list of globs, e.g. \"log_*.csv\")");
  if (files->is_string()) {
    s.files.push_back(files->as_string()->get());
  } else if (files->is_array()) {
    for (const toml::node& f : *files->as_array()) {
      if (!f.is_string()) c.fail(&f, Checker::key_where(w, "files"), "expected strings");
      s.files.push_back(f.as_string()->get());
    }
  } else {
    c.fail(files, Checker::key_where(w, "files"), "expected a string or a list of strings");
  }
  if (s.files.empty()) c.fail(files, Checker::key_where(w, "files"), "lists no file");
  for (const auto& f : s.files) {
    if (f.empty()) c.fail(files, Checker::key_where(w, "files"), "an empty pattern");
    if (std::filesystem::path(f).is_absolute()) {
      c.fail(files, Checker::key_where(w, "files"),
             "\"" + f + "\" is absolute; patterns are relative to --dir");
    }
  }

  const toml::table* recv = c.table(t, "receive_time", w);
  const toml::table* row = c.table(t, "row_time", w);
  if (recv && row) {
    c.fail(row, w,
           "give either receive_time (a time column) or row_time (a fixed period), not both");
  }
  if (!recv && !row) {
    c.fail(&t, w,
           "missing receive_time = { column = \"...\", unit = \"ns\" } or row_time = "
           "{ period_s = ... }");
  }
  if (recv) s.receive_time = c.time_column(*recv, "receive_time", w);
  if (row) {
    const std::string rw = w + ", row_time";
    c.known_keys(*row, rw, {"period_s", "start_s"});
    double period = *c.number(*row, "period_s", rw, true);
    if (period <= 0.0) c.fail(row->get("period_s"), rw, "key 'period_s' must be > 0");
    s.period_ns = ns_from_seconds(period);
    if (!s.period_ns) c.fail(row->get("period_s"), rw, "key 'period_s' " + kBeyondClock);
    if (*s.period_ns <= 0) c.fail(row->get("period_s"), rw, "key 'period_s' is below 1 ns");
    const auto start = ns_from_seconds(c.number(*row, "start_s", rw, false).value_or(0.0));
    if (!start) c.fail(row->get("start_s"), rw, "key 'start_s' " + kBeyondClock);
    s.start_ns = *start;
  }
  if (const toml::table* src = c.table(t, "source_time", w)) {
    s.source_time = c.time_column(*src, "source_time", w);
  }
  if (const toml::table* seq = c.table(t, "sequence", w)) {
    const std::string sw = w + ", sequence";
    c.known_keys(*seq, sw, {"column"});
    s.sequence_column = *c.string(*seq, "column", sw, true);
    if (s.sequence_column->empty()) c.fail(seq, sw, "key 'column' must not be empty");
  }
  if (auto hole = c.number(t, "max_hole_s", w, false)) {
    if (*hole <= 0.0)
      c.fail(t.get("max_hole_s"), Checker::key_where(w, "max_hole_s"), "expected a number > 0");
    const auto ns = ns_from_seconds(*hole);
    if (!ns) c.fail(t.get("max_hole_s"), Checker::key_where(w, "max_hole_s"), kBeyondClock);
    s.max_hole_ns = *ns;
  }

  const toml::node* channels = t.get("channel");
  if (!channels) {
    c.fail(&t, w, "declares no channel (add [[stream.channel]] tables after it)");
  }
  if (!channels->is_array_of_tables()) {
    c.fail(channels, Checker::key_where(w, "channel"), "expected [[stream.channel]] tables");
  }
  std::size_t i = 0;
  for (const toml::node& ch : *channels->as_array()) {
    ChannelMapping cm =
        parse_channel(c, *ch.as_table(), w + ", channel[" + std::to_string(++i) + "]");
    for (const auto& other : s.channels) {
      if (other.spec.name == cm.spec.name) {
        c.fail(&ch, w, "channel '" + cm.spec.name + "' is declared twice");
      }
    }
    s.channels.push_back(std::move(cm));
  }
  if (s.channels.empty()) c.fail(channels, w, "declares no channel");
  return s;
}

Mapping parse_table(const Checker& c, const toml::table& root) {
  Mapping m;
  c.known_keys(root, "", {"mission", "stream"});
  if (const toml::table* mission = c.table(root, "mission", "")) {
    c.known_keys(*mission, "[mission]", {"vehicle", "site", "task", "notes", "name"});
    if (mission->get("name")) {
      c.fail(mission->get("name"), "[mission]",
             "key 'name' is not read from a mapping: name the mission with --mission");
    }
    m.meta.vehicle = c.string(*mission, "vehicle", "[mission]", false).value_or("");
    m.meta.site = c.string(*mission, "site", "[mission]", false).value_or("");
    m.meta.task = c.string(*mission, "task", "[mission]", false).value_or("");
    m.meta.notes = c.string(*mission, "notes", "[mission]", false).value_or("");
  }
  const toml::node* streams = root.get("stream");
  if (!streams) c.fail(nullptr, "", "declares no stream (add a [[stream]] table)");
  if (!streams->is_array_of_tables()) {
    c.fail(streams, "key 'stream'", "expected [[stream]] tables");
  }
  std::size_t i = 0;
  for (const toml::node& s : *streams->as_array()) {
    StreamMapping sm = parse_stream(c, *s.as_table(), i++);
    for (const auto& other : m.streams) {
      if (other.name == sm.name) c.fail(&s, "", "stream '" + sm.name + "' is declared twice");
      // Datasets name their columns by channel, so channel names are unique in a mission.
      for (const auto& a : other.channels) {
        for (const auto& b : sm.channels) {
          if (a.spec.name == b.spec.name) {
            c.fail(&s, "stream '" + sm.name + "'",
                   "channel '" + b.spec.name + "' is also declared by stream '" + other.name +
                       "' (channel names must be unique within a mission)");
          }
        }
      }
    }
    m.streams.push_back(std::move(sm));
  }
  if (m.streams.empty()) c.fail(streams, "", "declares no stream");
  return m;
}

}  // namespace

std::int64_t ns_per_unit(TimeUnit unit) {
  switch (unit) {
    case TimeUnit::Nanoseconds:
      return 1;
    case TimeUnit::Microseconds:
      return 1'000;
    case TimeUnit::Milliseconds:
      return 1'000'000;
    case TimeUnit::Seconds:
      return 1'000'000'000;
  }
  return 1;
}

std::string_view to_string(TimeUnit unit) {
  switch (unit) {
    case TimeUnit::Nanoseconds:
      return "ns";
    case TimeUnit::Microseconds:
      return "us";
    case TimeUnit::Milliseconds:
      return "ms";
    case TimeUnit::Seconds:
      return "s";
  }
  return "ns";
}

StreamSpec StreamMapping::spec() const {
  StreamSpec s;
  s.name = name;
  s.source = "import";
  s.has_source_time = source_time.has_value();
  for (const auto& ch : channels) s.channels.push_back(ch.spec);
  return s;
}

Mapping parse_mapping(std::string_view text, const std::string& name) {
  Checker checker(name);
  toml::table root;
  try {
    root = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    throw Error(name + ": line " + std::to_string(e.source().begin.line) + ", column " +
                std::to_string(e.source().begin.column) +
                ": TOML syntax error: " + std::string(e.description()));
  }
  Mapping m = parse_table(checker, root);
  m.path = name;
  return m;
}

Mapping load_mapping(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open mapping " + path.string());
  std::ostringstream text;
  text << in.rdbuf();
  Mapping m = parse_mapping(text.str(), path.string());
  m.path = path;
  return m;
}

}  // namespace anemone::logger
