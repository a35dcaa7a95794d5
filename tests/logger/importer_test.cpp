// The CSV importer and its mappings, hermetic: small files written into a TempDir, imported into
// a real SQLite file.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "anemone/logger/importer.hpp"
#include "anemone/logger/lock.hpp"
#include "anemone/logger/mapping.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/schema/error.hpp"
#include "support.hpp"

using namespace anemone;
using namespace anemone::logger;

namespace {

// One stream "s" from f*.csv: time t in ms, channels a (state) and b (control).
const std::string kSimple = R"(
[[stream]]
name = "s"
files = "f*.csv"
receive_time = { column = "t", unit = "ms" }

[[stream.channel]]
name = "a"
column = "a"
role = "state"

[[stream.channel]]
name = "b"
column = "b"
role = "control"
)";

// Two streams shaped like the Tartan exports.
const std::string kTwoStreams = R"(
[mission]
vehicle = "test rov"
site = "tank"
task = "unit test"
notes = "written by importer_test"

[[stream]]
name = "control"
files = "wrench_*.csv"
receive_time = { column = "%time", unit = "ns" }

[[stream.channel]]
name = "tau_x"
column = "fx"
unit = "N"
role = "control"

[[stream.channel]]
name = "tau_N"
column = "tz"
unit = "N m"
role = "control"
scale = 2.0
offset = 1.0

[[stream]]
name = "state"
files = ["nav_*.csv"]
receive_time = { column = "%time", unit = "ns" }
source_time = { column = "stamp", unit = "s" }
sequence = { column = "seq" }

[[stream.channel]]
name = "depth"
column = "z"
unit = "m"
role = "state"
resolution = 0.1

[[stream.channel]]
name = "heading"
column = "yaw"
unit = "deg"
role = "state"
scale = 57.29577951308232
resolution = 0.5
angle = true
)";

struct Fixture {
  test::TempDir tmp;
  std::filesystem::path data = tmp / "data";
  schema::Database db = schema::Database::open(tmp / "test.db");
  MissionStore store{db};

  Fixture() { std::filesystem::create_directory(data); }

  void file(const std::string& name, const std::string& text) {
    test::write_file(data / name, text);
  }
  std::string path(const std::string& name) const { return (data / name).string(); }

  ImportSummary run(const std::string& mapping, const std::string& mission = "m",
                    OnError on_error = OnError::Stop, std::size_t chunk_rows = 4096) {
    ImportOptions options;
    options.dir = data;
    options.mission = mission;
    options.on_error = on_error;
    options.chunk_rows = chunk_rows;
    return import_files(store, parse_mapping(mapping, "m.toml"), options);
  }

  // The message of the Error an import throws ("(no error)" when it succeeds).
  std::string error(const std::string& mapping, const std::string& mission = "m") {
    try {
      run(mapping, mission);
    } catch (const Error& e) {
      return e.what();
    }
    return "(no error)";
  }

  SampleBatch samples(const std::string& mission, const std::string& stream) {
    auto m = store.get_mission(mission);
    auto s = store.find_stream(m.id, stream);
    REQUIRE(s);
    return store.read(s->id);
  }

  // Everything an import writes, as text, to compare before and after a failed one.
  std::string snapshot() {
    std::string out;
    for (const char* sql :
         {"SELECT group_concat(name || ':' || state, ';') FROM missions",
          "SELECT group_concat(mission_id || ':' || name, ';') FROM streams",
          "SELECT count(*) || ':' || total(count) || ':' || total(length(vals)) FROM chunks",
          "SELECT group_concat(kind || ':' || start_ns || ':' || lost, ';') FROM gaps",
          "SELECT group_concat(file_name || ':' || sha256, ';') FROM imports",
          "SELECT count(*) FROM events", "SELECT count(*) FROM channels"}) {
      auto s = db.prepare(sql);
      s.step();
      out += (s.is_null(0) ? std::string("-") : s.column_text(0)) + "\n";
    }
    return out;
  }
};

std::string thrown(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

// ---- a normal import ---------------------------------------------------------------------------

TEST_CASE("an import stores both streams with their channels, times and scaled values",
          "[logger][import]") {
  Fixture fx;
  fx.file("wrench_0.csv",
          "%time,fx,tz\n"
          "1000000000,0.5,1\n"
          "1000000100,0.25,-1\n");
  fx.file("nav_0.csv",
          "%time,seq,stamp,z,yaw\n"
          "1000000050,7,0.999999950,0.5,3.141592653589793\n"
          "1100000000,8,1.1,0.6,-1.5707963267948966\n");
  auto summary = fx.run(kTwoStreams, "dive");
  CHECK(summary.created);
  CHECK(summary.mission == "dive");
  CHECK(summary.rows == 4);
  CHECK(summary.skipped == 0);
  REQUIRE(summary.files.size() == 2);
  CHECK(summary.files[0].name == "wrench_0.csv");
  CHECK(summary.files[0].rows == 2);
  CHECK(summary.files[1].stream == "state");

  auto m = fx.store.get_mission("dive");
  CHECK(m.state == MissionState::Closed);
  CHECK(m.closed_at.has_value());
  CHECK(m.meta.vehicle == "test rov");
  CHECK(m.meta.site == "tank");
  CHECK(m.meta.task == "unit test");
  CHECK(m.meta.notes == "written by importer_test");

  auto streams = fx.store.streams(m.id);
  REQUIRE(streams.size() == 2);
  CHECK(streams[0].spec.name == "control");
  CHECK(streams[0].spec.source == "import");
  CHECK_FALSE(streams[0].spec.has_source_time);
  REQUIRE(streams[0].spec.channels.size() == 2);
  CHECK(streams[0].spec.channels[1].name == "tau_N");
  CHECK(streams[0].spec.channels[1].unit == "N m");
  CHECK(streams[0].spec.channels[1].role == Role::Control);
  CHECK(streams[1].spec.has_source_time);
  CHECK(streams[1].spec.channels[0].resolution == 0.1);
  CHECK(streams[1].spec.channels[1].is_angle);
  CHECK(streams[1].spec.channels[1].unit == "deg");

  auto control = fx.samples("dive", "control");
  REQUIRE(control.size() == 2);
  CHECK(control.recv_ns == std::vector<std::int64_t>{1000000000, 1000000100});
  CHECK(control.value(0, 0) == 0.5);
  CHECK(control.value(0, 1) == 3.0);   // 1 * 2 + 1
  CHECK(control.value(1, 1) == -1.0);  // -1 * 2 + 1
  CHECK(control.src_ns.empty());
  CHECK(control.seq.empty());

  auto state = fx.samples("dive", "state");
  REQUIRE(state.size() == 2);
  CHECK(state.src_ns == std::vector<std::int64_t>{999999950, 1100000000});
  CHECK(state.seq == std::vector<std::int64_t>{7, 8});
  CHECK(state.value(0, 1) == Approx(180.0).epsilon(1e-15));
  CHECK(state.value(1, 1) == Approx(-90.0).epsilon(1e-15));

  auto imports = fx.store.imports(m.id);
  REQUIRE(imports.size() == 2);
  CHECK(imports[0].file_name == "wrench_0.csv");
  CHECK(imports[0].stream_name == "control");
  CHECK(imports[0].sha256.size() == 64);
  CHECK(imports[1].rows == 2);
}

TEST_CASE("files are imported in numeric order, so f10 follows f9", "[logger][import]") {
  Fixture fx;
  // Written in a scrambled order; each file's time tells its position.
  for (int k : {10, 1, 9, 2, 0}) {
    fx.file("f" + std::to_string(k) + ".csv", "t,a,b\n" + std::to_string(k * 100) + ",1,2\n");
  }
  auto summary = fx.run(kSimple);
  std::vector<std::string> names;
  for (const auto& f : summary.files) names.push_back(f.name);
  CHECK(names == std::vector<std::string>{"f0.csv", "f1.csv", "f2.csv", "f9.csv", "f10.csv"});
  auto s = fx.samples("m", "s");
  CHECK(s.recv_ns ==
        std::vector<std::int64_t>{0, 100'000'000, 200'000'000, 900'000'000, 1'000'000'000});
  CHECK(summary.streams[0].out_of_order == 0);
}

TEST_CASE("natural order compares digit runs as numbers", "[logger][import]") {
  CHECK(natural_less("wrench_9.csv", "wrench_10.csv"));
  CHECK_FALSE(natural_less("wrench_10.csv", "wrench_9.csv"));
  CHECK(natural_less("a2b3", "a2b10"));
  CHECK(natural_less("a.csv", "b.csv"));
  CHECK(natural_less("f1.csv", "f1a.csv"));
  CHECK(natural_less("f01.csv", "f1.csv"));  // equal numbers: byte order decides
  CHECK_FALSE(natural_less("x", "x"));
}

TEST_CASE("a glob selects only matching files, patterns in their order", "[logger][import]") {
  test::TempDir dir;
  for (const char* n : {"b_2.csv", "a_10.csv", "a_3.csv", "notes.txt", ".a_1.csv"}) {
    test::write_file(dir / n, "x\n");
  }
  StreamMapping s;
  s.name = "s";
  s.files = {"b_*.csv", "a_*.csv", "b_2.csv"};
  CHECK(resolve_files(dir.path(), s, "m.toml") ==
        std::vector<std::string>{"b_2.csv", "a_3.csv", "a_10.csv"});
  s.files = {"c_*.csv"};
  CHECK(thrown([&] { resolve_files(dir.path(), s, "m.toml"); }) ==
        "m.toml: stream 's': no file in " + dir.path().string() + " matches \"c_*.csv\"");
}

TEST_CASE("samples are appended in chunks of the configured size", "[logger][import]") {
  Fixture fx;
  std::string text = "t,a,b\n";
  for (int i = 0; i < 10; ++i) text += std::to_string(i) + "," + std::to_string(i) + ",0\n";
  fx.file("f.csv", text);
  fx.run(kSimple, "m", OnError::Stop, 4);
  auto s = fx.db.prepare("SELECT count FROM chunks ORDER BY id");
  std::vector<std::int64_t> counts;
  while (s.step()) counts.push_back(s.column_int(0));
  CHECK(counts == std::vector<std::int64_t>{4, 4, 2});
  auto all = fx.samples("m", "s");
  REQUIRE(all.size() == 10);
  CHECK(all.value(9, 0) == 9.0);
}

// ---- what real files contain -------------------------------------------------------------------

TEST_CASE("CRLF, trailing commas and quoted names import like plain CSV", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "\"t\",\"a\",\"b\",\r\n0,1.5,2,\r\n1,2.5,3,\r\n\r\n");
  auto summary = fx.run(kSimple);
  CHECK(summary.rows == 2);
  auto s = fx.samples("m", "s");
  CHECK(s.value(1, 0) == 2.5);
  CHECK(s.recv_ns[1] == 1'000'000);
}

TEST_CASE("empty fields and nan/inf text are stored as NaN and counted", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,,1\n1,nan,2\n2,-inf,Infinity\n3,4,5\n");
  auto summary = fx.run(kSimple);
  CHECK(summary.rows == 4);
  REQUIRE(summary.files.size() == 1);
  CHECK(summary.files[0].no_reading == 4);
  CHECK(summary.files[0].non_finite == 3);
  CHECK(summary.streams[0].no_reading == 4);
  auto s = fx.samples("m", "s");
  CHECK(std::isnan(s.value(0, 0)));
  CHECK(s.value(0, 1) == 1.0);
  CHECK(std::isnan(s.value(1, 0)));
  CHECK(std::isnan(s.value(2, 0)));  // -inf is no reading, never a value
  CHECK(std::isnan(s.value(2, 1)));
  CHECK(s.value(3, 0) == 4.0);
}

TEST_CASE("out-of-order and duplicate receive times are kept in file order and counted",
          "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n10,1,0\n10,2,0\n5,3,0\n11,4,0\n11.000001,5,0\n");
  auto summary = fx.run(kSimple);
  CHECK(summary.streams[0].out_of_order == 1);
  CHECK(summary.streams[0].duplicate_times == 1);
  CHECK(summary.files[0].out_of_order == 1);
  CHECK(summary.files[0].duplicate_times == 1);
  CHECK(summary.streams[0].holes == 0);
  auto s = fx.samples("m", "s");
  // A burst a nanosecond apart keeps its exact times.
  CHECK(s.recv_ns ==
        std::vector<std::int64_t>{10'000'000, 10'000'000, 5'000'000, 11'000'000, 11'000'001});
}

TEST_CASE("sequence jumps are recorded as drops with the number lost", "[logger][import]") {
  Fixture fx;
  fx.file("wrench_0.csv", "%time,fx,tz\n0,0,0\n");
  // Two files: the sequence continues across the split (no drop there), then jumps by 3.
  fx.file("nav_1.csv", "%time,seq,stamp,z,yaw\n100,1,0,0,0\n200,2,0,0,0\n");
  fx.file("nav_2.csv", "%time,seq,stamp,z,yaw\n300,3,0,0,0\n700,7,0,0,0\n800,7,0,0,0\n");
  auto summary = fx.run(kTwoStreams);
  const auto& state = summary.streams[1];
  CHECK(state.drops == 1);
  CHECK(state.lost == 3);
  CHECK(state.sequence_repeats == 1);
  auto m = fx.store.get_mission("m");
  auto gaps = fx.store.gaps(m.id);
  REQUIRE(gaps.size() == 1);
  CHECK(gaps[0].kind == GapKind::Drop);
  CHECK(gaps[0].lost == 3);
  CHECK(gaps[0].start_ns == 300);
  CHECK(gaps[0].end_ns == 700);
  CHECK(gaps[0].stream_id == fx.store.find_stream(m.id, "state")->id);
  CHECK(gaps[0].note.find("nav_2.csv line 3") != std::string::npos);
}

TEST_CASE("receive-time holes longer than max_hole_s are recorded as holes", "[logger][import]") {
  Fixture fx;
  // Holes of exactly 1 s are not recorded, 1.5 s are; a late row does not fake one.
  fx.file("f.csv", "t,a,b\n0,0,0\n1000,0,0\n2500,0,0\n2000,0,0\n2600,0,0\n");
  auto summary = fx.run(kSimple);
  CHECK(summary.streams[0].holes == 1);
  CHECK(summary.streams[0].longest_hole_ns == 1'500'000'000);
  auto gaps = fx.store.gaps(fx.store.get_mission("m").id);
  REQUIRE(gaps.size() == 1);
  CHECK(gaps[0].kind == GapKind::Hole);
  CHECK(gaps[0].start_ns == 1'000'000'000);
  CHECK(gaps[0].end_ns == 2'500'000'000);

  std::string tight = kSimple;
  tight.replace(tight.find("receive_time"), 0, "max_hole_s = 0.4\n");
  auto again = fx.run(tight, "m2");
  // 0->1 s and 1->2.5 s; the late row at 2.0 s does not turn 2.0->2.6 s into a hole.
  CHECK(again.streams[0].holes == 2);
}

TEST_CASE("time from the row number gives row k the time start + k * period", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "u,y\n1,2\n3,4\n5,6\n");
  const std::string mapping = R"(
[[stream]]
name = "tanks"
files = "f.csv"
row_time = { period_s = 4.0, start_s = 8 }
[[stream.channel]]
name = "u"
column = "u"
unit = "V"
role = "control"
)";
  fx.run(mapping);
  auto s = fx.samples("m", "tanks");
  CHECK(s.recv_ns == std::vector<std::int64_t>{8'000'000'000, 12'000'000'000, 16'000'000'000});
  CHECK(s.value(2, 0) == 5.0);
}

// Regression (hostile mappings): times beyond int64 nanoseconds wrapped around (a mission
// "starting" in 1679 or 2262, one bogus hole per row) and the import exited 0.
TEST_CASE("mapping times beyond the nanosecond clock are refused", "[logger][import][mapping]") {
  auto error = [](const std::string& row) {
    return thrown([&] {
      parse_mapping("[[stream]]\nname = \"s\"\nfiles = \"a.csv\"\n" + row +
                        "\n[[stream.channel]]\nname = \"x\"\ncolumn = \"x\"\nrole = "
                        "\"state\"\n",
                    "bad.toml");
    });
  };
  const std::string beyond = "must be within +-9.2e9 s";
  CHECK_THAT(error("row_time = { period_s = 1e300 }"), Catch::Contains("'period_s' " + beyond));
  CHECK_THAT(error("row_time = { period_s = 1, start_s = -1e300 }"),
             Catch::Contains("'start_s' " + beyond));
  CHECK_THAT(error("receive_time = { column = \"t\", unit = \"s\" }\nmax_hole_s = 1e300"),
             Catch::Contains("'max_hole_s': " + beyond));
  // Representable settings whose rows run past the clock: the import stops at the first such row
  // and stores nothing.
  Fixture fx;
  std::string rows = "u\n";
  for (int k = 0; k < 20; ++k) rows += "1\n";
  fx.file("g.csv", rows);
  const std::string mapping = R"(
[[stream]]
name = "tanks"
files = "g.csv"
row_time = { period_s = 9e8 }
[[stream.channel]]
name = "u"
column = "u"
role = "control"
)";
  CHECK_THROWS_WITH(fx.run(mapping), Catch::Contains("g.csv: line 13: row 11 of row_time"));
}

TEST_CASE("a skipped row of a row-time stream leaves its time empty and a drop record",
          "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "u\n1\nbad\n3\n");
  const std::string mapping = R"(
[[stream]]
name = "tanks"
files = "f.csv"
row_time = { period_s = 4 }
[[stream.channel]]
name = "u"
column = "u"
role = "control"
)";
  ImportOptions options;
  options.dir = fx.data;
  options.mission = "m";
  options.on_error = OnError::Skip;
  auto summary = import_files(fx.store, parse_mapping(mapping, "m.toml"), options);
  CHECK(summary.skipped == 1);
  CHECK(summary.streams[0].drops == 1);
  CHECK(summary.streams[0].lost == 1);
  auto s = fx.samples("m", "tanks");
  CHECK(s.recv_ns == std::vector<std::int64_t>{0, 8'000'000'000});
}

TEST_CASE("time columns in s, ms and us convert exactly to nanoseconds", "[logger][import]") {
  CHECK(parse_time_ns("1669909208.879527696", TimeUnit::Seconds) == 1669909208879527696);
  CHECK(parse_time_ns("1669909208879527696", TimeUnit::Nanoseconds) == 1669909208879527696);
  CHECK(parse_time_ns("1.5", TimeUnit::Milliseconds) == 1'500'000);
  CHECK(parse_time_ns("-2.000001", TimeUnit::Microseconds) == -2'000);
  CHECK(parse_time_ns(" 4 \r", TimeUnit::Seconds) == 4'000'000'000);
  CHECK(parse_time_ns("1e3", TimeUnit::Milliseconds) == 1'000'000'000);
  CHECK(parse_time_ns(".5", TimeUnit::Seconds) == 500'000'000);
  CHECK_FALSE(parse_time_ns("", TimeUnit::Seconds));
  CHECK_FALSE(parse_time_ns(".", TimeUnit::Seconds));
  CHECK_FALSE(parse_time_ns("12:00", TimeUnit::Seconds));
  CHECK_FALSE(parse_time_ns("nan", TimeUnit::Seconds));
  CHECK_FALSE(parse_time_ns("99999999999", TimeUnit::Seconds));  // beyond int64 ns
}

// ---- errors: one test per path, each naming file, line and column ------------------------------

// What --on-error stop adds to a problem that skip mode would skip.
const std::string kSkipRowHint =
    "; nothing was imported (--on-error skip would skip this row and every other bad row, list "
    "them per file, and import the rest)";
const std::string kSkipFileHint =
    "; nothing was imported (--on-error skip would skip this empty file and import the rest)";

TEST_CASE("an empty file stops the import with FILE: line 1: empty file", "[logger][import]") {
  Fixture fx;
  fx.file("f1.csv", "t,a,b\n0,1,2\n");
  fx.file("f2.csv", "");
  CHECK(fx.error(kSimple) == fx.path("f2.csv") + ": line 1: empty file" + kSkipFileHint);
  CHECK_FALSE(fx.store.find_mission("m"));
}

TEST_CASE("a field that is not a number names its line and column", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,1,2\n1,1,abc\n");
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 3, column 3 (b): expected a number (or an empty "
                                 "field), found \"abc\"" +
                                 kSkipRowHint);
}

TEST_CASE("a bad receive time names its line and column", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,1,2\n12:00,1,2\n");
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 3, column 1 (t): bad time: expected a time in ms, found "
                                 "\"12:00\"" +
                                 kSkipRowHint);
}

TEST_CASE("an empty receive time is an error, not a reading", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n,1,2\n");
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 2, column 1 (t): empty time field: expected a time in ms, "
                                 "found \"\"" +
                                 kSkipRowHint);
}

TEST_CASE("a bad sequence number names its line and column", "[logger][import]") {
  Fixture fx;
  fx.file("wrench_0.csv", "%time,fx,tz\n0,0,0\n");
  fx.file("nav_0.csv", "%time,seq,stamp,z,yaw\n100,1.5,0,0,0\n");
  CHECK(fx.error(kTwoStreams) ==
        fx.path("nav_0.csv") +
            ": line 2, column 2 (seq): expected an integer sequence number, found \"1.5\"" +
            kSkipRowHint);
}

TEST_CASE("binary garbage in a row names its line and column", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", std::string("t,a,b\n0,1,2\n1,\0\0\x01,2\n", 18));
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 3, column 2 (a): binary data (byte 0x00) where text "
                                 "was expected" +
                                 kSkipRowHint);
}

TEST_CASE("invalid UTF-8 in a row names its line and column", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,1,2\n1,2,\xC3\x28\n");
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 3, column 3 (b): invalid UTF-8 (byte 0xc3) where text "
                                 "was expected" +
                                 kSkipRowHint);
}

TEST_CASE("a header without a mapped column names the column and lists the header",
          "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,c\n0,1,2\n");
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 1: no column \"b\" (channel 'b' of stream 's' in "
                                 "m.toml); the header has: t, a, c");
}

TEST_CASE("a mapped column that appears twice in the header is refused", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b,a\n0,1,2,3\n");
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 1: the column \"a\" (channel 'a') appears more than "
                                 "once in the header");
}

TEST_CASE("a truncated last line names the first missing column", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,1,2\n1,1");
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 3, column 3 (b): the line ends after 2 fields, "
                                 "expected 3 (as in the header)" +
                                 kSkipRowHint);
}

TEST_CASE("a line with extra fields is refused", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,1,2,3,4\n");
  CHECK(fx.error(kSimple) ==
        fx.path("f.csv") + ": line 2, column 4: found 5 fields, expected 3 (as in the header)" +
            kSkipRowHint);
}

TEST_CASE("an unterminated quote in a row names its line and column", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,\"1,2\n");
  CHECK(fx.error(kSimple) == fx.path("f.csv") +
                                 ": line 2, column 2 (a): unterminated quoted field (expected a "
                                 "closing '\"' before the end of the line)" +
                                 kSkipRowHint);
}

TEST_CASE("a glob that matches no file names the pattern and the directory", "[logger][import]") {
  Fixture fx;
  CHECK(fx.error(kSimple) ==
        "m.toml: stream 's': no file in " + fx.data.string() + " matches \"f*.csv\"");
}

// ---- policies --------------------------------------------------------------------------------

TEST_CASE("skip mode skips, counts and reports bad lines per file", "[logger][import]") {
  Fixture fx;
  fx.file("f1.csv", "t,a,b\n0,1,2\n1,x,2\n2,3,4\n");
  std::string many = "t,a,b\n";
  for (int i = 0; i < 8; ++i) many += std::to_string(10 + i) + ",bad,0\n";
  many += "20,5,6\n";
  fx.file("f2.csv", many);
  fx.file("f3.csv", "");
  auto summary = fx.run(kSimple, "m", OnError::Skip);
  REQUIRE(summary.files.size() == 3);
  CHECK(summary.files[0].rows == 2);
  CHECK(summary.files[0].skipped == 1);
  REQUIRE(summary.files[0].reasons.size() == 1);
  CHECK(summary.files[0].reasons[0] ==
        fx.path("f1.csv") +
            ": line 3, column 2 (a): expected a number (or an empty field), found \"x\"");
  CHECK(summary.files[1].rows == 1);
  CHECK(summary.files[1].skipped == 8);
  CHECK(summary.files[1].reasons.size() == 5);  // the first few reasons only
  CHECK(summary.files[1].reasons[4].find(": line 6, column 2 (a)") != std::string::npos);
  CHECK(summary.files[2].rows == 0);
  REQUIRE(summary.files[2].reasons.size() == 1);
  CHECK(summary.files[2].reasons[0] == fx.path("f3.csv") + ": line 1: empty file");
  CHECK(summary.rows == 3);
  CHECK(summary.skipped == 9);
  CHECK(fx.samples("m", "s").size() == 3);
  auto imports = fx.store.imports(fx.store.get_mission("m").id);
  REQUIRE(imports.size() == 3);
  CHECK(imports[1].skipped == 8);
}

TEST_CASE("stop mode stops at the first bad line even when later lines are worse",
          "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,1,2\n1,x,2\n2,y,2\n");
  CHECK(fx.error(kSimple).find(": line 3, column 2 (a)") != std::string::npos);
}

TEST_CASE("a failed import leaves the database exactly as it was", "[logger][import]") {
  Fixture fx;
  fx.file("f1.csv", "t,a,b\n0,1,2\n");
  fx.run(kSimple, "first");
  const std::string before = fx.snapshot();

  // Into the existing mission: the second file's third line is bad.
  fx.file("f2.csv", "t,a,b\n1,1,2\n2,1,2\n3,oops,2\n");
  std::string first_only = kSimple;
  first_only.replace(first_only.find("f*.csv"), 6, "f2.csv");
  CHECK(fx.error(first_only, "first").find(fx.path("f2.csv") + ": line 4, column 2 (a)") == 0);
  CHECK(fx.snapshot() == before);

  // Into a new mission: the mission it would have created is not left behind.
  CHECK(fx.error(kSimple, "second").find(fx.path("f2.csv") + ": line 4") == 0);
  CHECK_FALSE(fx.store.find_mission("second"));
  CHECK(fx.snapshot() == before);
}

TEST_CASE("a failure while writing rolls back the mission the import created", "[logger][import]") {
  Fixture fx;
  fx.file("f.csv", "t,a,b\n0,1,2\n");
  const std::string before = fx.snapshot();
  // The files parse; the store then refuses the mission name inside the write transaction.
  CHECK(fx.error(kSimple, std::string("bad\0name", 8)) ==
        "a mission name must not contain a NUL byte");
  CHECK(fx.snapshot() == before);
}

TEST_CASE("importing the same file into the same mission twice is refused, naming the file",
          "[logger][import]") {
  Fixture fx;
  fx.file("f1.csv", "t,a,b\n0,1,2\n");
  fx.run(kSimple, "m");
  const std::string before = fx.snapshot();
  const std::string message = fx.error(kSimple, "m");
  CHECK(message.rfind(fx.path("f1.csv") + " is already imported into mission 'm' (as f1.csv,", 0) ==
        0);
  CHECK(fx.snapshot() == before);
  // Renamed, the content is still recognised.
  std::filesystem::rename(fx.data / "f1.csv", fx.data / "f9.csv");
  CHECK(fx.error(kSimple, "m").find(" is already imported into mission 'm'") != std::string::npos);
  // The same file may go into a different mission.
  auto other = fx.run(kSimple, "other");
  CHECK(other.rows == 1);
  CHECK(fx.samples("other", "s").size() == 1);
}

TEST_CASE("two files with the same content in one import are refused", "[logger][import]") {
  Fixture fx;
  fx.file("f1.csv", "t,a,b\n0,1,2\n");
  fx.file("f2.csv", "t,a,b\n0,1,2\n");
  CHECK(fx.error(kSimple).rfind(fx.path("f2.csv") + " has the same content as " + fx.path("f1.csv"),
                                0) == 0);
  CHECK_FALSE(fx.store.find_mission("m"));
}

TEST_CASE("a second import into an existing mission appends new files", "[logger][import]") {
  Fixture fx;
  fx.file("f1.csv", "t,a,b\n0,1,2\n1,1,2\n");
  fx.run(kSimple, "m");
  fx.file("f2.csv", "t,a,b\n2,5,6\n");
  std::string second = kSimple;
  second.replace(second.find("f*.csv"), 6, "f2.csv");
  auto summary = fx.run(second, "m");
  CHECK_FALSE(summary.created);
  auto s = fx.samples("m", "s");
  REQUIRE(s.size() == 3);
  CHECK(s.value(2, 0) == 5.0);
  CHECK(fx.store.imports(fx.store.get_mission("m").id).size() == 2);
  CHECK(fx.store.streams(fx.store.get_mission("m").id).size() == 1);
}

TEST_CASE("appending with a stream that differs from the mission's is refused",
          "[logger][import]") {
  Fixture fx;
  fx.file("f1.csv", "t,a,b\n0,1,2\n");
  fx.run(kSimple, "m");
  fx.file("g.csv", "t,a,b\n5,1,2\n");
  std::string changed = kSimple;
  changed.replace(changed.find("f*.csv"), 6, "g.csv");
  changed.replace(changed.find("role = \"control\""), 16, "role = \"state\"");
  const std::string before = fx.snapshot();
  const std::string message = fx.error(changed, "m");
  CHECK(message.rfind("m.toml: stream 's' does not match stream 's' of mission 'm': the mission "
                      "has a [] state, b [] control; receive time only; the mapping declares a "
                      "[] state, b [] state;",
                      0) == 0);
  CHECK(fx.snapshot() == before);
}

TEST_CASE("a mission being recorded by a live recorder is not imported into", "[logger][import]") {
  Fixture fx;
  fx.file("f1.csv", "t,a,b\n0,1,2\n");
  auto m = fx.store.create_mission({"live", "", "", "", ""});  // state recording
  MissionLock lock(fx.db.path(), m.id);
  const std::string before = fx.snapshot();
  CHECK(fx.error(kSimple, "live") == "mission 'live' is being recorded (pid " +
                                         std::to_string(::getpid()) +
                                         "); import into it after the recording ends");
  CHECK(fx.snapshot() == before);
}

// ---- mapping validation ----------------------------------------------------------------------

TEST_CASE("mapping errors name the file, the line and the key", "[logger][import][mapping]") {
  auto error = [](const std::string& text) {
    return thrown([&] { parse_mapping(text, "bad.toml"); });
  };
  CHECK(error("[[stream]]\nname = \"s\"\nfiles = \"*.csv\"\nreceive_time = { column = \"t\", "
              "unit = \"ns\" }\n[[stream.channel]]\nname = \"x\"\ncolumn = \"x\"\nrole = "
              "\"sate\"\n") ==
        "bad.toml: line 8: stream 's', channel[1], channel 'x': key 'role': expected control, "
        "state or other, found \"sate\"");
  CHECK(error("[[stream]]\nname = \"s\"\nfiles = \"*.csv\"\nreceive_time = { column = \"t\", "
              "unit = \"sec\" }\n[[stream.channel]]\nname = \"x\"\ncolumn = \"x\"\nrole = "
              "\"state\"\n") ==
        "bad.toml: line 4: stream 's', receive_time: key 'unit': expected ns, us, ms or s, found "
        "\"sec\"");
  CHECK(error("[[stream]]\nname = \"s\"\nfiles = \"*.csv\"\nrow_time = { period_s = 4 }\n"
              "[[stream.channel]]\nname = \"x\"\ncolumn = \"x\"\nrole = \"state\"\nscael = 2\n") ==
        "bad.toml: line 9: stream 's', channel[1], channel 'x': unknown key 'scael' (expected one "
        "of: name, column, unit, role, scale, offset, resolution, angle)");
  CHECK(error("[[stream]]\nname = \"s\"\nrow_time = { period_s = 4 }\n") ==
        "bad.toml: line 1: stream 's': missing key 'files' (a glob or a list of globs, e.g. "
        "\"log_*.csv\")");
  CHECK(error("[[stream]]\nname = \"s\"\nfiles = \"a.csv\"\n[[stream.channel]]\nname = \"x\"\n"
              "column = \"x\"\nrole = \"state\"\n")
            .find("bad.toml: line 1: stream 's': missing receive_time") == 0);
  CHECK(error("[[stream]]\nname = \"s\"\nfiles = \"a.csv\"\nrow_time = { period_s = -1 }\n"
              "[[stream.channel]]\nname = \"x\"\ncolumn = \"x\"\nrole = \"state\"\n") ==
        "bad.toml: line 4: stream 's', row_time: key 'period_s' must be > 0");
  CHECK(error("[[stream]]\nname = \"s\"\nfiles = \"a.csv\"\nrow_time = { period_s = 1 }\n") ==
        "bad.toml: line 1: stream 's': declares no channel (add [[stream.channel]] tables after "
        "it)");
  CHECK(error("[mission]\nvehicle = \"v\"\n") ==
        "bad.toml: declares no stream (add a [[stream]] table)");
  CHECK(error("[[stream]\n").find("bad.toml: line 1, column ") == 0);
  CHECK(error("[[stream]\n").find("TOML syntax error") != std::string::npos);
}

TEST_CASE("a mapping refuses channel names repeated within or across streams",
          "[logger][import][mapping]") {
  const std::string s1 =
      "[[stream]]\nname = \"a\"\nfiles = \"a.csv\"\nrow_time = { period_s = 1 }\n"
      "[[stream.channel]]\nname = \"x\"\ncolumn = \"x\"\nrole = \"state\"\n";
  const std::string s2 =
      "[[stream]]\nname = \"b\"\nfiles = \"b.csv\"\nrow_time = { period_s = 1 }\n"
      "[[stream.channel]]\nname = \"x\"\ncolumn = \"y\"\nrole = \"state\"\n";
  CHECK(thrown([&] { parse_mapping(s1 + s2, "dup.toml"); }) ==
        "dup.toml: line 9: stream 'b': channel 'x' is also declared by stream 'a' (channel names "
        "must be unique within a mission)");
  const std::string twice =
      s1 + "[[stream.channel]]\nname = \"x\"\ncolumn = \"z\"\nrole = \"state\"\n";
  CHECK(thrown([&] { parse_mapping(twice, "dup.toml"); }) ==
        "dup.toml: line 9: stream 'a': channel 'x' is declared twice");
}

TEST_CASE("a mapping file is loaded with its defaults", "[logger][import][mapping]") {
  test::TempDir dir;
  test::write_file(dir / "m.toml", kTwoStreams);
  Mapping m = load_mapping(dir / "m.toml");
  CHECK(m.path == dir / "m.toml");
  REQUIRE(m.streams.size() == 2);
  CHECK(m.streams[0].max_hole_ns == 1'000'000'000);
  CHECK(m.streams[0].channels[0].scale == 1.0);
  CHECK(m.streams[0].channels[0].offset == 0.0);
  CHECK_FALSE(m.streams[0].channels[0].spec.resolution);
  CHECK(m.streams[1].source_time->unit == TimeUnit::Seconds);
  CHECK(m.streams[1].sequence_column == "seq");
  CHECK(m.meta.vehicle == "test rov");
  CHECK(thrown([&] { load_mapping(dir / "none.toml"); }) ==
        "cannot open mapping " + (dir / "none.toml").string());
}

// ---- the command
// ---------------------------------------------------------------------------------

TEST_CASE("anemone import reports skipped lines, fails with exit 1 and rejects bad policies",
          "[logger][import][cli]") {
  test::TempDir tmp;
  std::filesystem::create_directory(tmp / "data");
  test::write_file(tmp / "m.toml", kSimple);
  test::write_file(tmp / "data" / "f1.csv", "t,a,b\r\n0,1,2\r\n1,x,2\r\n2,3,4\r\n");
  const std::string db = (tmp / "cli.db").string();
  const std::vector<std::string> base = {"--db",
                                         db,
                                         "import",
                                         "--mapping",
                                         (tmp / "m.toml").string(),
                                         "--dir",
                                         (tmp / "data").string()};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return test::run_anemone(args);
  };

  auto stop = with({"--mission", "a"});
  CHECK(stop.exit_code == 1);
  CHECK(stop.out.empty());
  CHECK(stop.err.find("anemone: error: " + (tmp / "data" / "f1.csv").string() +
                      ": line 3, column 2 (a): expected a number") != std::string::npos);

  auto skip = with({"--mission", "a", "--on-error", "skip", "--json"});
  INFO(skip.err);
  REQUIRE(skip.exit_code == 0);
  auto j = nlohmann::json::parse(skip.out);
  CHECK(j["mission"] == "a");
  CHECK(j["rows"] == 2);
  CHECK(j["skipped"] == 1);
  CHECK(j["streams"][0]["name"] == "s");
  CHECK(j["streams"][0]["samples"] == 2);
  REQUIRE(j["files"].size() == 1);
  CHECK(j["files"][0]["name"] == "f1.csv");
  CHECK(j["files"][0]["rows"] == 2);
  CHECK(j["files"][0]["skipped"] == 1);
  CHECK(j["files"][0]["reasons"][0].get<std::string>().find(": line 3, column 2 (a)") !=
        std::string::npos);

  test::write_file(tmp / "data" / "f2.csv", "t,a,b\n9,1,2\n");
  auto text = with({"--mission", "b", "--on-error", "skip"});
  CHECK(text.exit_code == 0);
  CHECK(text.out.find("imported 2 file(s) into mission 'b' (new, closed)") == 0);
  CHECK(text.out.find("line 3, column 2 (a): expected a number") != std::string::npos);

  auto usage = with({"--mission", "c", "--on-error", "maybe"});
  CHECK(usage.exit_code == 2);
}
