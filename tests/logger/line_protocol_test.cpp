#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "anemone/logger/line_protocol.hpp"
#include "anemone/logger/vehicle_config.hpp"

using namespace anemone::logger;

namespace {

// Collects what the decoder hands out (copies, since a Sample's values live only in the call).
struct Collector : SampleSink {
  struct Row {
    std::size_t stream;
    std::int64_t recv_ns;
    std::optional<std::int64_t> src_ns, seq;
    std::vector<double> values;
  };
  std::vector<Row> rows;
  void on_sample(const Sample& s) override {
    rows.push_back({s.stream, s.recv_ns, s.src_ns, s.seq, {s.values.begin(), s.values.end()}});
  }
};

const VehicleConfig& rov() {
  static const VehicleConfig config = parse_vehicle_config(R"(
[[streams]]
name = "control"
role = "control"
source_time = true
channels = [ { name = "tau_x", unit = "N" }, { name = "tau_z", unit = "N" },
             { name = "tau_N", unit = "N m" } ]
[[streams]]
name = "state"
role = "state"
channels = [ { name = "depth", unit = "m" }, { name = "heading", unit = "deg", angle = true } ]
)",
                                                           "test.toml");
  return config;
}

}  // namespace

TEST_CASE("the brief's example line becomes one control sample with source time and seq",
          "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  d.decode_line(
      R"({"stream":"control","t":1669909208.879,"seq":17,"tau_x":0.16,"tau_z":7.89,"tau_N":-0.19})",
      42, c);
  REQUIRE(c.rows.size() == 1);
  const auto& r = c.rows[0];
  CHECK(r.stream == 0);
  CHECK(r.recv_ns == 42);
  REQUIRE(r.src_ns);
  CHECK(*r.src_ns == 1669909208879000000LL);  // parsed from its digits, exactly
  CHECK(r.seq == 17);
  CHECK(r.values == std::vector<double>{0.16, 7.89, -0.19});
  CHECK(d.counters().samples == 1);
  CHECK(d.counters().bad() == 0);
}

TEST_CASE("a channel missing from a line is stored as NaN", "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  d.decode_line(R"({"stream":"state","heading":181.5})", 1, c);
  d.decode_line(R"({"stream":"state","depth":null,"heading":3})", 2, c);
  REQUIRE(c.rows.size() == 2);
  CHECK(std::isnan(c.rows[0].values[0]));
  CHECK(c.rows[0].values[1] == 181.5);
  CHECK(std::isnan(c.rows[1].values[0]));
  CHECK_FALSE(c.rows[0].src_ns);  // the state stream declares no source time
}

TEST_CASE("every line of a datagram is decoded, with CRLF and blank lines tolerated",
          "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  d.decode_lines("{\"stream\":\"state\",\"depth\":1}\r\n\n  \n{\"stream\":\"state\",\"depth\":2}",
                 5, c);
  REQUIRE(c.rows.size() == 2);
  CHECK(c.rows[1].values[0] == 2.0);
  CHECK(d.counters().lines == 2);
}

TEST_CASE("malformed lines are counted with a reason and never stop the decoder",
          "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  const std::vector<std::string> bad = {
      "garbage",
      "{",
      R"({"stream":"state","depth":1)",
      R"({"stream":"state","depth":1} trailing)",
      R"({"stream":"state","depth":"1.5"})",
      R"({"stream":"state","depth":[1]})",
      R"({"stream":"state","depth":1,})",
      R"({"stream":"state",depth:1})",
      R"({"depth":1})",
      R"({"stream":7,"depth":1})",
      R"({"stream":"control","t":"noon","tau_x":1})",
      R"({"stream":"state","seq":1.5,"depth":1})",
      R"({"stream":"state","depth":1e999})",
      R"({"stream":"state","depth":+1})",
      std::string("{\"stream\":\"sta\x01te\"}"),
      std::string("\xff\xfe\x00\x01", 4),
  };
  for (const auto& line : bad) d.decode_line(line, 1, c);
  CHECK(c.rows.empty());
  CHECK(d.counters().malformed == static_cast<std::int64_t>(bad.size()));
  CHECK_FALSE(d.last_problem().empty());
  d.decode_line(R"({"stream":"state","depth":4.5})", 2, c);
  REQUIRE(c.rows.size() == 1);
  CHECK(c.rows[0].values[0] == 4.5);
}

TEST_CASE("unknown streams are dropped and unknown channels counted, keeping the rest",
          "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  d.decode_line(R"({"stream":"sonar","range":3})", 1, c);
  d.decode_line(R"({"stream":"state","depth":2,"pitch":4})", 1, c);
  d.decode_line(R"({"stream":"state","pitch":4})", 1, c);  // nothing of the stream: no row
  CHECK(d.counters().unknown_stream == 1);
  CHECK(d.counters().unknown_channel == 2);
  REQUIRE(c.rows.size() == 1);
  CHECK(c.rows[0].values[0] == 2.0);
}

TEST_CASE("a line without t for a stream declaring source time is counted and dropped",
          "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  d.decode_line(R"({"stream":"control","tau_x":1})", 1, c);
  CHECK(c.rows.empty());
  CHECK(d.counters().missing_time == 1);
}

TEST_CASE("escaped keys and strings decode, and keys may come in any order", "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  d.decode_line(R"({ "heading" : 10 , "st\u0061te_x":1, "stream" : "st\u0061te" })", 1, c);
  REQUIRE(c.rows.size() == 1);
  CHECK(c.rows[0].stream == 1);
  CHECK(c.rows[0].values[1] == 10.0);
  CHECK(d.counters().unknown_channel == 1);  // "state_x"
}

TEST_CASE("an oversized line is counted as oversized, not parsed", "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  std::string line =
      R"({"stream":"state","depth":1,"pad":")" + std::string(kMaxLineBytes, 'x') + "\"}";
  d.decode_line(line, 1, c);
  CHECK(c.rows.empty());
  CHECK(d.counters().oversized == 1);
}

TEST_CASE("the flat JSON parser reports the column of the first error", "[logger][line]") {
  FlatJson j;
  CHECK_FALSE(j.parse(R"({"a" 1})"));
  CHECK(j.error() == "expected ':' at column 6");
  REQUIRE(j.parse(R"({"a":-12,"b":2.5e3,"c":true,"d":null,"e":"x\"y"})"));
  REQUIRE(j.members().size() == 5);
  CHECK(j.find("a")->exact == -12);
  CHECK(j.find("b")->number == 2500.0);
  CHECK_FALSE(j.find("b")->exact);
  CHECK(j.find("c")->number == 1.0);
  CHECK(j.find("e")->text == "x\"y");
}

TEST_CASE("the line splitter joins lines across reads and drops an oversized one whole",
          "[logger][line]") {
  LineSplitter s;
  std::vector<std::string> lines;
  int oversized = 0;
  auto on_line = [&](std::string_view l) { lines.emplace_back(l); };
  auto on_big = [&] { ++oversized; };
  s.feed("ab", on_line, on_big);
  s.feed("c\nde", on_line, on_big);
  s.feed(std::string(kMaxLineBytes + 10, 'z'), on_line, on_big);
  s.feed("zz\nlast", on_line, on_big);
  s.finish(on_line);
  CHECK(lines == std::vector<std::string>{"abc", "last"});
  CHECK(oversized == 1);
}

TEST_CASE("seconds convert to nanoseconds and absurd times are rejected", "[logger][line]") {
  CHECK(seconds_to_ns(1.5) == 1'500'000'000);
  CHECK(seconds_to_ns(-0.25) == -250'000'000);
  CHECK_FALSE(seconds_to_ns(1e12));
  CHECK_FALSE(seconds_to_ns(std::nan("")));
}

TEST_CASE("a line's source time is exact to the nanosecond, as the CSV importer's",
          "[logger][line]") {
  LineDecoder d(rov());
  Collector c;
  // Through a double, 1735123456.123456789 s is 1735123456123456717 ns (72 ns off).
  for (const char* t : {"1735123456.123456789", "1735123456.0000000019", "-0.5", "12", "1.5e3"}) {
    d.decode_line(std::string(R"({"stream":"control","t":)") + t + R"(,"tau_x":1})", 7, c);
  }
  REQUIRE(c.rows.size() == 5);
  CHECK(c.rows[0].src_ns == 1735123456123456789LL);
  CHECK(c.rows[1].src_ns == 1735123456000000001LL);  // digits past the ninth are truncated
  CHECK(c.rows[2].src_ns == -500000000LL);
  CHECK(c.rows[3].src_ns == 12000000000LL);
  CHECK(c.rows[4].src_ns == 1500000000000LL);  // an exponent goes through a double
  CHECK(d.counters().bad() == 0);
  // Beyond int64 nanoseconds (about 292 years) is malformed, as before.
  d.decode_line(R"({"stream":"control","t":1e11,"tau_x":1})", 7, c);
  CHECK(c.rows.size() == 5);
  CHECK(d.counters().malformed == 1);
}
