#pragma once
// The line protocol of live telemetry: one flat JSON object per line, one or more lines per
// UDP datagram (or a stream of lines on standard input), e.g.
//
//   {"stream":"control","t":1669909208.879,"seq":17,"tau_x":0.16,"tau_z":7.89,"tau_N":-0.19}
//
//   stream  required, a stream of the vehicle config
//   t       the vehicle's time in seconds (any epoch), required iff the stream declares
//           source_time; ignored otherwise
//   seq     optional integer; gaps in it are recorded as drops
//   other   channel values: numbers, or null for "no reading"; a channel missing from the line
//           is stored as NaN; a key the stream does not declare is counted (unknown_channel)
//           and the rest of the line is kept
//
// Anything else (not an object, nested values, a string where a number belongs, trailing
// text) is counted as malformed and dropped; nothing a sender does stops the decoder.
//
// The parser is hand-written for this flat format: it allocates nothing per line in the
// common case (no escapes in keys) and decodes the example line above in about 1 us, 4 to 6
// times faster than nlohmann::json's DOM parse of the same line (docs/record.md).

#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/logger/source.hpp"
#include "anemone/logger/vehicle_config.hpp"

namespace anemone::logger {

// Largest datagram or line accepted; larger ones are counted as oversized and dropped.
inline constexpr std::size_t kMaxLineBytes = 8192;

// A parsed flat JSON object. Views point into the parsed line or into the object's own
// storage (keys and strings with escapes); they stay valid until the next parse().
class FlatJson {
 public:
  enum class Kind { Number, String, Null, Bool };
  struct Member {
    std::string_view key;
    Kind kind = Kind::Null;
    double number = 0;                  // Number (and Bool as 0/1)
    std::optional<std::int64_t> exact;  // Number written as an integer that fits int64
    std::string_view text;              // String; Number: its token as written
  };

  // Parses one line. Returns false, with error() saying what and at which byte column
  // (1-based), when the line is not one flat JSON object.
  bool parse(std::string_view line);
  const std::vector<Member>& members() const { return members_; }
  const Member* find(std::string_view key) const;
  const std::string& error() const { return error_; }

 private:
  bool fail(std::size_t column, std::string what);
  bool parse_string(std::string_view line, std::size_t& pos, std::string_view& out);
  bool parse_value(std::string_view line, std::size_t& pos, Member& member);

  std::vector<Member> members_;
  std::deque<std::string> decoded_;  // deque: growing it never moves earlier strings
  std::size_t decoded_used_ = 0;
  std::string error_;
};

// Turns lines into samples for the streams of a vehicle config.
class LineDecoder {
 public:
  // `config` must outlive the decoder; its has_source_time flags decide whether `t` is needed.
  explicit LineDecoder(const VehicleConfig& config);

  // Decodes every line of `text` (split at '\n', a trailing '\r' dropped, blank lines skipped),
  // all with receive time `recv_ns`.
  void decode_lines(std::string_view text, std::int64_t recv_ns, SampleSink& sink);
  void decode_line(std::string_view line, std::int64_t recv_ns, SampleSink& sink);

  SourceCounters& counters() { return counters_; }
  const SourceCounters& counters() const { return counters_; }
  // The latest rejected line's reason, e.g. "malformed line: expected ':' at column 9".
  const std::string& last_problem() const { return last_problem_; }
  void note_problem(std::string problem) { last_problem_ = std::move(problem); }

 private:
  const VehicleConfig& config_;
  FlatJson json_;
  std::vector<double> row_;
  SourceCounters counters_;
  std::string last_problem_;
};

// Cuts a byte stream (standard input, a file, a serial device) into lines. A line longer than
// kMaxLineBytes is dropped up to its newline and reported through `on_oversized`.
class LineSplitter {
 public:
  using LineFn = std::function<void(std::string_view)>;
  // Feeds bytes; calls `on_line` for each complete line (without its '\n').
  void feed(std::string_view bytes, const LineFn& on_line,
            const std::function<void()>& on_oversized);
  // At end of input: the unterminated last line, if any.
  void finish(const LineFn& on_line);

 private:
  std::string pending_;
  bool discarding_ = false;
};

// Seconds (as sent in `t`) to nanoseconds, rounded; nullopt when not finite or out of range.
std::optional<std::int64_t> seconds_to_ns(double seconds);

}  // namespace anemone::logger
