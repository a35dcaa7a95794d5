#include "anemone/logger/line_protocol.hpp"

#include <charconv>
#include <cmath>
#include <limits>

#include "anemone/logger/importer.hpp"

namespace anemone::logger {
namespace {

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

void skip_blanks(std::string_view s, std::size_t& pos) {
  while (pos < s.size() && is_blank(s[pos])) ++pos;
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

void append_utf8(std::string& out, std::uint32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xc0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3f));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xe0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    out += static_cast<char>(0x80 | (cp & 0x3f));
  } else {
    out += static_cast<char>(0xf0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3f));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    out += static_cast<char>(0x80 | (cp & 0x3f));
  }
}

// Keeps problem texts short and printable: a line may be binary garbage.
std::string excerpt(std::string_view line) {
  std::string out;
  for (char c : line.substr(0, 60)) {
    auto u = static_cast<unsigned char>(c);
    out += (u >= 0x20 && u < 0x7f) ? c : '?';
  }
  if (line.size() > 60) out += "...";
  return out;
}

}  // namespace

SourceCounters& SourceCounters::operator+=(const SourceCounters& o) {
  datagrams += o.datagrams;
  lines += o.lines;
  samples += o.samples;
  malformed += o.malformed;
  bad_checksum += o.bad_checksum;
  unknown_stream += o.unknown_stream;
  unknown_channel += o.unknown_channel;
  missing_time += o.missing_time;
  oversized += o.oversized;
  unmapped += o.unmapped;
  return *this;
}

std::optional<std::int64_t> seconds_to_ns(double seconds) {
  // int64 nanoseconds reach about 292 years either side of the epoch.
  if (!std::isfinite(seconds) || std::fabs(seconds) > 9.2e9) return std::nullopt;
  return static_cast<std::int64_t>(std::llround(seconds * 1e9));
}

// ---- FlatJson ---------------------------------------------------------------------------------

bool FlatJson::fail(std::size_t column, std::string what) {
  error_ = std::move(what) + " at column " + std::to_string(column + 1);
  return false;
}

const FlatJson::Member* FlatJson::find(std::string_view key) const {
  for (const Member& m : members_) {
    if (m.key == key) return &m;
  }
  return nullptr;
}

bool FlatJson::parse_string(std::string_view s, std::size_t& pos, std::string_view& out) {
  // pos is at the opening quote.
  const std::size_t start = ++pos;
  while (pos < s.size() && s[pos] != '"' && s[pos] != '\\') {
    if (static_cast<unsigned char>(s[pos]) < 0x20) {
      return fail(pos, "control character in a string");
    }
    ++pos;
  }
  if (pos >= s.size()) return fail(start - 1, "unterminated string");
  if (s[pos] == '"') {  // the common case: no escapes, a view into the line
    out = s.substr(start, pos - start);
    ++pos;
    return true;
  }
  if (decoded_used_ == decoded_.size()) decoded_.emplace_back();
  std::string& buffer = decoded_[decoded_used_++];
  buffer.assign(s.substr(start, pos - start));
  while (pos < s.size() && s[pos] != '"') {
    char c = s[pos];
    if (static_cast<unsigned char>(c) < 0x20) return fail(pos, "control character in a string");
    if (c != '\\') {
      buffer += c;
      ++pos;
      continue;
    }
    if (++pos >= s.size()) break;
    switch (s[pos]) {
      case '"':
        buffer += '"';
        break;
      case '\\':
        buffer += '\\';
        break;
      case '/':
        buffer += '/';
        break;
      case 'b':
        buffer += '\b';
        break;
      case 'f':
        buffer += '\f';
        break;
      case 'n':
        buffer += '\n';
        break;
      case 'r':
        buffer += '\r';
        break;
      case 't':
        buffer += '\t';
        break;
      case 'u': {
        std::uint32_t cp = 0;
        for (int i = 0; i < 4; ++i) {
          int h = (pos + 1 < s.size()) ? hex_value(s[pos + 1]) : -1;
          if (h < 0) return fail(pos, "bad \\u escape");
          cp = cp * 16 + static_cast<std::uint32_t>(h);
          ++pos;
        }
        // A lone surrogate cannot be encoded; substitute U+FFFD rather than reject the line.
        if (cp >= 0xd800 && cp <= 0xdfff) cp = 0xfffd;
        append_utf8(buffer, cp);
        break;
      }
      default:
        return fail(pos, "unknown escape");
    }
    ++pos;
  }
  if (pos >= s.size()) return fail(start - 1, "unterminated string");
  ++pos;
  out = buffer;
  return true;
}

bool FlatJson::parse_value(std::string_view s, std::size_t& pos, Member& m) {
  if (pos >= s.size()) return fail(pos, "expected a value");
  char c = s[pos];
  if (c == '"') {
    m.kind = Kind::String;
    return parse_string(s, pos, m.text);
  }
  if (c == '{' || c == '[') {
    return fail(pos, "nested objects and arrays are not part of the line protocol");
  }
  if (s.compare(pos, 4, "null") == 0) {
    m.kind = Kind::Null;
    m.number = std::numeric_limits<double>::quiet_NaN();
    pos += 4;
    return true;
  }
  if (s.compare(pos, 4, "true") == 0 || s.compare(pos, 5, "false") == 0) {
    m.kind = Kind::Bool;
    m.number = s[pos] == 't' ? 1.0 : 0.0;
    pos += s[pos] == 't' ? 4 : 5;
    return true;
  }
  if (c != '-' && (c < '0' || c > '9')) return fail(pos, "expected a value");
  std::size_t end = pos;
  bool integral = true;
  while (end < s.size()) {
    char d = s[end];
    if (d == '.' || d == 'e' || d == 'E') {
      integral = false;
    } else if (!((d >= '0' && d <= '9') || d == '-' || d == '+')) {
      break;
    }
    ++end;
  }
  const char* first = s.data() + pos;
  const char* last = s.data() + end;
  auto [ptr, ec] = std::from_chars(first, last, m.number);
  if (ec == std::errc::result_out_of_range) {
    return fail(pos, "number out of range");
  }
  if (ec != std::errc() || ptr != last) return fail(pos, "bad number");
  m.kind = Kind::Number;
  m.text = std::string_view(first, static_cast<std::size_t>(last - first));
  m.exact.reset();
  if (integral) {
    std::int64_t v = 0;
    auto [iptr, iec] = std::from_chars(first, last, v);
    if (iec == std::errc() && iptr == last) m.exact = v;
  }
  pos = end;
  return true;
}

bool FlatJson::parse(std::string_view s) {
  members_.clear();
  decoded_used_ = 0;
  error_.clear();
  std::size_t pos = 0;
  skip_blanks(s, pos);
  if (pos >= s.size() || s[pos] != '{') return fail(pos, "expected '{'");
  ++pos;
  skip_blanks(s, pos);
  if (pos < s.size() && s[pos] == '}') {
    ++pos;
  } else {
    while (true) {
      skip_blanks(s, pos);
      if (pos >= s.size() || s[pos] != '"') return fail(pos, "expected a key in double quotes");
      Member m;
      if (!parse_string(s, pos, m.key)) return false;
      skip_blanks(s, pos);
      if (pos >= s.size() || s[pos] != ':') return fail(pos, "expected ':'");
      ++pos;
      skip_blanks(s, pos);
      if (!parse_value(s, pos, m)) return false;
      members_.push_back(m);
      skip_blanks(s, pos);
      if (pos < s.size() && s[pos] == ',') {
        ++pos;
        continue;
      }
      if (pos < s.size() && s[pos] == '}') {
        ++pos;
        break;
      }
      return fail(pos, "expected ',' or '}'");
    }
  }
  skip_blanks(s, pos);
  if (pos != s.size()) return fail(pos, "text after the object");
  return true;
}

// ---- LineDecoder ------------------------------------------------------------------------------

LineDecoder::LineDecoder(const VehicleConfig& config) : config_(config) {
  std::size_t widest = 0;
  for (const auto& s : config.streams) widest = std::max(widest, s.channels.size());
  row_.resize(widest);
}

void LineDecoder::decode_lines(std::string_view text, std::int64_t recv_ns, SampleSink& sink) {
  while (!text.empty()) {
    std::size_t nl = text.find('\n');
    std::string_view line = text.substr(0, nl);
    decode_line(line, recv_ns, sink);
    if (nl == std::string_view::npos) break;
    text.remove_prefix(nl + 1);
  }
}

void LineDecoder::decode_line(std::string_view line, std::int64_t recv_ns, SampleSink& sink) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  bool blank = true;
  for (char c : line) blank = blank && is_blank(c);
  if (blank) return;
  ++counters_.lines;
  if (line.size() > kMaxLineBytes) {
    ++counters_.oversized;
    last_problem_ = "line of " + std::to_string(line.size()) + " bytes exceeds the limit of " +
                    std::to_string(kMaxLineBytes);
    return;
  }
  if (!json_.parse(line)) {
    ++counters_.malformed;
    last_problem_ = "malformed line: " + json_.error() + ": " + excerpt(line);
    return;
  }
  const FlatJson::Member* stream_member = json_.find("stream");
  if (!stream_member || stream_member->kind != FlatJson::Kind::String) {
    ++counters_.malformed;
    last_problem_ = "malformed line: no \"stream\" string: " + excerpt(line);
    return;
  }
  auto index = config_.stream_index(stream_member->text);
  if (!index) {
    ++counters_.unknown_stream;
    last_problem_ = "unknown stream '" + excerpt(stream_member->text) + "'";
    return;
  }
  const StreamConfig& stream = config_.streams[*index];
  Sample sample;
  sample.stream = *index;
  sample.recv_ns = recv_ns;
  const std::size_t n = stream.channels.size();
  std::fill(row_.begin(), row_.begin() + static_cast<std::ptrdiff_t>(n),
            std::numeric_limits<double>::quiet_NaN());
  bool any_value = false;
  bool any_unknown = false;
  for (const FlatJson::Member& m : json_.members()) {
    if (&m == stream_member) continue;
    if (m.key == "t") {
      // Parsed from its digits, as the CSV importer parses times: exact to the nanosecond, where
      // a double holds about 0.24 us at present-day epoch values.
      const auto ns = m.kind == FlatJson::Kind::Number && seconds_to_ns(m.number)
                          ? parse_time_ns(m.text, TimeUnit::Seconds)
                          : std::nullopt;
      if (!ns) {
        ++counters_.malformed;
        last_problem_ = "malformed line: \"t\" must be a number of seconds: " + excerpt(line);
        return;
      }
      if (stream.has_source_time) sample.src_ns = ns;
      continue;
    }
    if (m.key == "seq") {
      if (m.kind != FlatJson::Kind::Number || !m.exact) {
        ++counters_.malformed;
        last_problem_ = "malformed line: \"seq\" must be an integer: " + excerpt(line);
        return;
      }
      sample.seq = m.exact;
      continue;
    }
    if (m.key == "stream") continue;  // a duplicate key; the first one named the stream
    auto channel = stream.channel_index(m.key);
    if (!channel) {
      any_unknown = true;
      ++counters_.unknown_channel;
      last_problem_ = "unknown channel '" + excerpt(m.key) + "' in stream '" + stream.name + "'";
      continue;
    }
    if (m.kind == FlatJson::Kind::Null) {
      row_[*channel] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    if (m.kind != FlatJson::Kind::Number) {
      ++counters_.malformed;
      last_problem_ = "malformed line: channel '" + stream.channels[*channel].spec.name +
                      "' must be a number or null: " + excerpt(line);
      return;
    }
    row_[*channel] = m.number;
    any_value = true;
  }
  if (stream.has_source_time && !sample.src_ns) {
    ++counters_.missing_time;
    last_problem_ =
        "line for stream '" + stream.name + "' has no \"t\" (the stream declares source_time)";
    return;
  }
  if (!any_value && any_unknown) return;  // nothing of this line belongs to the stream
  sample.values = std::span<const double>(row_.data(), n);
  ++counters_.samples;
  sink.on_sample(sample);
}

// ---- LineSplitter -----------------------------------------------------------------------------

void LineSplitter::feed(std::string_view bytes, const LineFn& on_line,
                        const std::function<void()>& on_oversized) {
  while (!bytes.empty()) {
    std::size_t nl = bytes.find('\n');
    std::string_view piece = bytes.substr(0, nl);
    if (!discarding_) {
      if (pending_.size() + piece.size() > kMaxLineBytes) {
        pending_.clear();
        discarding_ = true;
        on_oversized();
      } else if (nl != std::string_view::npos && pending_.empty()) {
        on_line(piece);  // whole line in this chunk: no copy
      } else {
        pending_.append(piece);
        if (nl != std::string_view::npos) {
          on_line(pending_);
          pending_.clear();
        }
      }
    }
    if (nl == std::string_view::npos) break;
    discarding_ = false;
    bytes.remove_prefix(nl + 1);
  }
}

void LineSplitter::finish(const LineFn& on_line) {
  if (!discarding_ && !pending_.empty()) on_line(pending_);
  pending_.clear();
  discarding_ = false;
}

}  // namespace anemone::logger
