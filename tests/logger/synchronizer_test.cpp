// The synchronizer against hand-computed values: samples written with MissionStore into an
// in-memory database, synchronized, and compared point by point.
#include <cmath>
#include <limits>

#include <catch2/catch.hpp>

#include "anemone/logger/dataset.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/schema/error.hpp"
#include "support.hpp"

using namespace anemone;
using namespace anemone::logger;

namespace {

// Interpolated values are a few floating-point operations away from the hand-computed ones.
constexpr double kTight = 1e-12;
constexpr std::int64_t kOrigin = 1'669'909'208'000'000'000;  // an epoch time, as in ROS exports
constexpr std::int64_t kMs = 1'000'000;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Fixture {
  schema::Database db = schema::Database::open_memory();
  MissionStore store{db};
  MissionInfo mission = store.create_mission({"m", "rov", "pool", "test", ""});

  std::int64_t stream(const std::string& name, bool source_time, std::vector<ChannelSpec> chans) {
    StreamSpec s;
    s.name = name;
    s.source = "test";
    s.has_source_time = source_time;
    s.channels = std::move(chans);
    return store.add_stream(mission.id, s);
  }
  // Appends rows at receive times `ms` (milliseconds after kOrigin), receive clock only.
  void rows(std::int64_t id, const std::vector<std::int64_t>& ms,
            const std::vector<std::vector<double>>& values) {
    SampleBatch b;
    b.channels = values.front().size();
    for (std::size_t i = 0; i < ms.size(); ++i) {
      b.add(kOrigin + ms[i] * kMs, std::nullopt, std::nullopt, values[i]);
    }
    store.append(id, b);
  }
  // Appends rows with receive and source times (milliseconds after kOrigin).
  void rows_src(std::int64_t id, const std::vector<std::int64_t>& recv_ms,
                const std::vector<std::int64_t>& src_ms,
                const std::vector<std::vector<double>>& values) {
    SampleBatch b;
    b.channels = values.front().size();
    for (std::size_t i = 0; i < recv_ms.size(); ++i) {
      b.add(kOrigin + recv_ms[i] * kMs, kOrigin + src_ms[i] * kMs, std::int64_t(i), values[i]);
    }
    store.append(id, b);
  }
  Dataset sync(SyncOptions o) { return synchronize(store, mission, o); }
};

ChannelSpec control(const std::string& name) { return {name, Role::Control, "N", {}, false}; }
ChannelSpec state(const std::string& name, const std::string& unit = "m") {
  return {name, Role::State, unit, {}, false};
}
ChannelSpec angle(const std::string& name) { return {name, Role::State, "deg", 0.5, true}; }

std::vector<double> column(const Dataset& ds, std::size_t segment, const std::string& name) {
  Eigen::VectorXd c =
      ds.segments.at(segment).data.col(static_cast<Eigen::Index>(ds.channel_index(name)));
  return {c.data(), c.data() + c.size()};
}

SyncOptions at(double rate, std::vector<std::string> channels = {}) {
  SyncOptions o;
  o.rate_hz = rate;
  o.channels = std::move(channels);
  return o;
}

}  // namespace

TEST_CASE("a control channel is held at the last command at or before each grid point",
          "[logger][sync]") {
  Fixture f;
  auto id = f.stream("control", false, {control("tau_x")});
  f.rows(id, {0, 130, 200, 410, 500}, {{1.0}, {2.0}, {3.0}, {4.0}, {5.0}});
  Dataset ds = f.sync(at(10.0));
  REQUIRE(ds.segments.size() == 1);
  CHECK(ds.segments[0].start_s == 0.0);
  // Grid 0, 0.1, ..., 0.5 s: 0.1 holds the command of 0 s, 0.2 is exactly the third command, 0.4
  // still holds it (the 0.41 s command is not applied yet).
  CHECK(column(ds, 0, "tau_x") == std::vector<double>{1.0, 1.0, 3.0, 3.0, 3.0, 5.0});
}

TEST_CASE("a state channel is interpolated linearly between its readings", "[logger][sync]") {
  Fixture f;
  auto id = f.stream("state", false, {state("depth")});
  f.rows(id, {0, 250, 500}, {{0.0}, {1.0}, {3.0}});
  Dataset ds = f.sync(at(10.0));
  REQUIRE(ds.segments.size() == 1);
  const std::vector<double> expected{0.0, 0.4, 0.8, 1.4, 2.2, 3.0};
  auto got = column(ds, 0, "depth");
  REQUIRE(got.size() == expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i)
    CHECK(got[i] == Approx(expected[i]).margin(kTight));
}

TEST_CASE("headings are unwrapped before interpolation and stored unwrapped", "[logger][sync]") {
  Fixture f;
  auto id = f.stream("state", false, {angle("heading")});
  // 350 -> 10 -> 30 crosses north going east (370, 390), then 50 degrees back west to 340.
  f.rows(id, {0, 100, 200, 300}, {{350.0}, {10.0}, {30.0}, {340.0}});
  Dataset ds = f.sync(at(20.0));
  REQUIRE(ds.segments.size() == 1);
  const std::vector<double> expected{350.0, 360.0, 370.0, 380.0, 390.0, 365.0, 340.0};
  auto got = column(ds, 0, "heading");
  REQUIRE(got.size() == expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i)
    CHECK(got[i] == Approx(expected[i]).margin(kTight));
  CHECK(ds.channels[0].is_angle);
}

TEST_CASE("a half-turn step is kept as +180 degrees whichever sign it was recorded with",
          "[logger][sync]") {
  Fixture f;
  auto id = f.stream("state", false, {angle("heading")});
  f.rows(id, {0, 100, 200}, {{0.0}, {-180.0}, {0.0}});
  Dataset ds = f.sync(at(10.0));
  // 0 -> -180 is a step of -180, taken as +180 (steps lie in (-180, 180]); -180 -> 0 is +180.
  CHECK(column(ds, 0, "heading") == std::vector<double>{0.0, 180.0, 360.0});
}

TEST_CASE("the grid is made of multiples of 1/rate from the mission origin", "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  auto s = f.stream("state", false, {state("depth")});
  f.rows(c, {0, 1000}, {{1.0}, {2.0}});
  f.rows(s, {130, 870}, {{0.0}, {7.4}});
  Dataset ds = f.sync(at(10.0));
  REQUIRE(ds.segments.size() == 1);
  // The state starts at 0.13 s: the first grid point with both streams is 0.2 s, the last 0.8 s.
  CHECK(ds.segments[0].start_s == 0.2);
  CHECK(ds.segments[0].samples() == 7);
  CHECK(ds.time_s(ds.segments[0], 6) == 0.8);
  auto depth = column(ds, 0, "depth");
  CHECK(depth.front() == Approx(0.7).margin(kTight));  // 7.4 * 70 / 740
  CHECK(depth.back() == Approx(6.7).margin(kTight));
  // The full grid spans the union of the data (0 to 1 s: 11 points), of which 7 are kept.
  CHECK(ds.report.grid_points_total == 11);
  CHECK(ds.report.grid_points_kept == 7);
  CHECK(ds.report.coverage() == Approx(7.0 / 11.0));
}

TEST_CASE("a source-clock stream is moved onto the receive clock by its 5th-percentile lag",
          "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  auto s = f.stream("state", true, {state("depth")});
  f.rows(c, {0, 5000}, {{1.0}, {2.0}});
  // 21 rows every 100 ms (source times 1000 .. 3000 ms). Lags (receive - source): 100 ms, except
  // row 0, stamped 500 ms late by a glitch (lag -400 ms), and row 20, buffered (lag 2000 ms).
  // Sorted, rank round(0.05 * 20) = 1 holds 100 ms: the glitch does not set the offset.
  std::vector<std::int64_t> recv, src;
  std::vector<std::vector<double>> v;
  for (int i = 0; i <= 20; ++i) {
    src.push_back(1000 + 100 * i);
    recv.push_back(src.back() + (i == 0 ? -400 : (i == 20 ? 2000 : 100)));
    v.push_back({0.1 * i});
  }
  f.rows_src(s, recv, src, v);
  Dataset ds = f.sync(at(10.0, {"depth"}));
  REQUIRE(ds.report.streams.size() == 1);
  const auto& use = ds.report.streams[0];
  CHECK(use.clock == Clock::Source);
  CHECK(use.offset_estimated);
  CHECK(use.offset_s == 0.1);
  // Mapped times 1.1 .. 3.1 s: the grid point 1.1 s is row 0, 3.1 s is row 20.
  REQUIRE(ds.segments.size() == 1);
  CHECK(ds.segments[0].start_s == 1.1);
  auto depth = column(ds, 0, "depth");
  REQUIRE(depth.size() == 21);
  for (int i = 0; i <= 20; ++i) CHECK(depth[i] == Approx(0.1 * i).margin(kTight));
}

TEST_CASE("a source-clock stream with a long hole in its source times is cut there",
          "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  f.rows(c, {0, 6000}, {{1.0}, {2.0}});  // sets the origin; not used below
  auto s = f.stream("state", true, {state("depth")});
  // Receive times are regular; the source times jump by 5 s after the first row.
  f.rows_src(s, {5100, 5300, 5500, 5800, 5900}, {100, 5100, 5300, 5500, 5800},
             {{0.0}, {1.0}, {2.0}, {4.0}, {5.0}});
  SyncOptions o = at(10.0, {"depth"});
  o.offsets_s["state"] = 0.2;
  Dataset ds = f.sync(o);
  // Mapped times: 0.3, 5.3, 5.5, 5.7, 6.0 s; the single point 0.3 s is too short to keep.
  REQUIRE(ds.segments.size() == 1);
  CHECK(ds.segments[0].start_s == 5.3);
  auto depth = column(ds, 0, "depth");
  const std::vector<double> expected{1.0, 1.5, 2.0, 3.0, 4.0, 13.0 / 3.0, 14.0 / 3.0, 5.0};
  REQUIRE(depth.size() == expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    CHECK(depth[i] == Approx(expected[i]).margin(kTight));
  }
  REQUIRE(ds.report.cuts.size() == 1);
  CHECK(ds.report.cuts[0].start_s == Approx(0.3));
  CHECK(ds.report.cuts[0].end_s == Approx(5.3));
  CHECK(ds.report.short_segment_points == 1);
  CHECK_FALSE(ds.report.streams[0].offset_estimated);
}

TEST_CASE("a given offset shifts a stream and the receive clock can be forced", "[logger][sync]") {
  Fixture f;
  auto s = f.stream("state", true, {state("depth")});
  f.rows_src(s, {0, 200}, {-1000, -800}, {{0.0}, {2.0}});
  SyncOptions o = at(10.0);
  o.clocks["state"] = Clock::Receive;
  o.offsets_s["state"] = 0.05;
  Dataset ds = f.sync(o);
  // Receive times + 50 ms: readings at 0.05 and 0.25 s, grid points 0.1 and 0.2 s.
  REQUIRE(ds.segments.size() == 1);
  CHECK(ds.segments[0].start_s == 0.1);
  auto depth = column(ds, 0, "depth");
  REQUIRE(depth.size() == 2);
  CHECK(depth[0] == Approx(0.5).margin(kTight));
  CHECK(depth[1] == Approx(1.5).margin(kTight));
  CHECK(ds.report.streams[0].clock == Clock::Receive);
  CHECK_FALSE(ds.report.streams[0].offset_estimated);
  CHECK(ds.report.streams[0].offset_s == 0.05);
}

TEST_CASE("a hole longer than max-gap in one stream splits the dataset into segments",
          "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  auto s = f.stream("state", false, {state("depth")});
  f.rows(c, {0, 500, 1000, 2600, 3000}, {{1.0}, {2.0}, {3.0}, {4.0}, {5.0}});
  f.rows(s, {0, 1000, 2000, 3000}, {{0.0}, {1.0}, {2.0}, {3.0}});
  Dataset ds = f.sync(at(5.0));  // grid every 0.2 s, max-gap 1 s
  // The control's 1.6 s hole (1.0 to 2.6 s) has no grid point inside it.
  REQUIRE(ds.segments.size() == 2);
  CHECK(ds.segments[0].start_s == 0.0);
  CHECK(ds.segments[0].samples() == 6);  // 0 .. 1.0 s
  CHECK(ds.segments[1].start_s == 2.6);
  CHECK(ds.segments[1].samples() == 3);  // 2.6 .. 3.0 s
  CHECK(ds.samples() == 9);
  CHECK(column(ds, 1, "tau_x") == std::vector<double>{4.0, 4.0, 5.0});
  REQUIRE(ds.report.cuts.size() == 1);
  CHECK(ds.report.cuts[0].stream == "control");
  CHECK(ds.report.cuts[0].start_s == 1.0);
  CHECK(ds.report.cuts[0].end_s == 2.6);
  CHECK(ds.report.cuts[0].channels.empty());
  CHECK(ds.report.grid_points_total == 16);
  CHECK(ds.report.grid_points_kept == 9);
}

TEST_CASE("a hole of exactly max-gap does not split", "[logger][sync]") {
  Fixture f;
  auto s = f.stream("state", false, {state("depth")});
  f.rows(s, {0, 1000}, {{0.0}, {1.0}});
  Dataset ds = f.sync(at(10.0));
  REQUIRE(ds.segments.size() == 1);
  CHECK(ds.segments[0].samples() == 11);
}

TEST_CASE("a channel whose readings stop for longer than max-gap splits like a stream gap",
          "[logger][sync]") {
  Fixture f;
  auto s = f.stream("state", false, {state("depth"), angle("heading")});
  // Depth has no reading (NaN) from 0.5 to 2.0 s while heading keeps arriving.
  f.rows(s, {0, 500, 1000, 1500, 2000, 2500},
         {{0.0, 10.0}, {0.5, 11.0}, {kNaN, 12.0}, {kNaN, 13.0}, {2.0, 14.0}, {2.5, 15.0}});
  Dataset ds = f.sync(at(2.0));
  REQUIRE(ds.segments.size() == 2);
  CHECK(ds.segments[0].samples() == 2);  // 0, 0.5
  CHECK(ds.segments[1].start_s == 2.0);
  CHECK(ds.segments[1].samples() == 2);  // 2.0, 2.5
  REQUIRE(ds.report.cuts.size() == 1);
  CHECK(ds.report.cuts[0].channels == std::vector<std::string>{"depth"});
  CHECK(ds.report.streams[0].non_finite == 2);
  CHECK(ds.report.streams[0].samples_dropped == 0);  // heading was read in every row
  // The notes say which channel and why.
  CHECK_THAT(ds.report.streams[0].notes,
             Catch::Contains("2 non-finite values (depth 2 of 6 rows) skipped as \"no reading\"") &&
                 Catch::Contains("where a row did not carry the channel"));
}

TEST_CASE("a non-finite value is no reading: the channel is interpolated across it",
          "[logger][sync]") {
  Fixture f;
  auto s = f.stream("state", false, {state("depth"), state("speed", "m/s")});
  const double inf = std::numeric_limits<double>::infinity();
  f.rows(s, {0, 100, 200}, {{0.0, 1.0}, {inf, 2.0}, {2.0, 3.0}});
  Dataset ds = f.sync(at(10.0));
  REQUIRE(ds.segments.size() == 1);
  auto depth = column(ds, 0, "depth");
  CHECK(depth[1] == Approx(1.0).margin(kTight));
  CHECK(column(ds, 0, "speed") == std::vector<double>{1.0, 2.0, 3.0});
  CHECK(ds.report.streams[0].non_finite == 1);
  CHECK_THAT(ds.report.streams[0].notes, Catch::Contains("(depth 1 of 3 rows (1 infinite))"));
}

TEST_CASE("out-of-order rows are sorted and of duplicate times the last stored is kept",
          "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  f.rows(c, {0, 200, 100, 100, 300}, {{1.0}, {3.0}, {2.0}, {2.5}, {4.0}});
  Dataset ds = f.sync(at(10.0));
  CHECK(column(ds, 0, "tau_x") == std::vector<double>{1.0, 2.5, 3.0, 4.0});
  const auto& use = ds.report.streams[0];
  CHECK(use.out_of_order == 2);
  CHECK(use.duplicates == 1);
  CHECK(use.samples_dropped == 1);
  CHECK(use.samples_used == 4);
}

TEST_CASE("no grid point is produced beyond a stream's data", "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  auto s = f.stream("state", false, {state("depth")});
  f.rows(c, {0, 400}, {{1.0}, {2.0}});
  f.rows(s, {0, 300, 900}, {{0.0}, {3.0}, {9.0}});
  Dataset ds = f.sync(at(10.0));
  REQUIRE(ds.segments.size() == 1);
  // The control ends at 0.4 s: holding its last command beyond it would invent samples.
  CHECK(ds.segments[0].samples() == 5);
  CHECK(ds.segments[0].end_s(ds.rate_hz) == Approx(0.4));
}

TEST_CASE("a derived rate of a ramp is its slope, in unit per second", "[logger][sync]") {
  Fixture f;
  auto s = f.stream("state", false, {state("depth")});
  f.rows(s, {0, 1000, 2000}, {{1.0}, {1.5}, {2.0}});
  SyncOptions o = at(10.0);
  o.derive = {"depth_rate"};
  Dataset ds = f.sync(o);
  REQUIRE(ds.channels.size() == 2);
  CHECK(ds.channels[1].name == "depth_rate");
  CHECK(ds.channels[1].unit == "m/s");
  CHECK(ds.channels[1].derived);
  for (double v : column(ds, 0, "depth_rate")) CHECK(v == Approx(0.5).margin(kTight));
  CHECK_THAT(ds.report.derivative_method, Catch::Contains("Savitzky-Golay"));
}

TEST_CASE("a derived rate of a parabola matches the stated Savitzky-Golay window",
          "[logger][sync]") {
  Fixture f;
  auto s = f.stream("state", false, {angle("heading")});
  // heading = t^2 (t in s) sampled on the grid itself, so interpolation is exact.
  std::vector<std::int64_t> ms;
  std::vector<std::vector<double>> v;
  for (int k = 0; k <= 10; ++k) {
    ms.push_back(100 * k);
    v.push_back({0.01 * k * k});
  }
  f.rows(s, ms, v);
  SyncOptions o = at(10.0);
  o.derive = {"heading_rate"};
  o.derive_window_s = 0.4;  // half-width m = 2 points
  Dataset ds = f.sync(o);
  auto d = column(ds, 0, "heading_rate");
  REQUIRE(d.size() == 11);
  CHECK(ds.channels[1].unit == "deg/s");
  CHECK(d[0] == Approx(0.1).margin(kTight));  // one-sided (0.01 - 0) / 0.1
  CHECK(d[1] == Approx(0.2).margin(kTight));  // m shrinks to 1: (0.04 - 0) / 0.2
  CHECK(d[5] == Approx(1.0).margin(kTight));  // centred fits are exact for a parabola: 2 t
  CHECK(d[8] == Approx(1.6).margin(kTight));
  CHECK(d[10] == Approx(1.9).margin(kTight));  // one-sided (1.0 - 0.81) / 0.1
}

TEST_CASE("a derived rate is never computed across a segment boundary", "[logger][sync]") {
  Fixture f;
  auto s = f.stream("state", false, {state("depth")});
  // Two ramps with different slopes separated by a 2 s hole; a window crossing the hole would mix
  // them.
  f.rows(s, {0, 1000, 3000, 4000}, {{0.0}, {1.0}, {10.0}, {12.0}});
  SyncOptions o = at(10.0);
  o.derive = {"depth_rate"};
  Dataset ds = f.sync(o);
  REQUIRE(ds.segments.size() == 2);
  for (double v : column(ds, 0, "depth_rate")) CHECK(v == Approx(1.0).margin(kTight));
  for (double v : column(ds, 1, "depth_rate")) CHECK(v == Approx(2.0).margin(kTight));
}

TEST_CASE("a segment of a single grid point is dropped and counted", "[logger][sync]") {
  Fixture f;
  auto s = f.stream("state", false, {state("depth")});
  f.rows(s, {0, 1000, 2950, 3050, 5000, 6000}, {{0.0}, {1.0}, {2.0}, {2.0}, {3.0}, {4.0}});
  Dataset ds = f.sync(at(10.0));
  // 2.95 .. 3.05 s holds only the grid point 3.0 s.
  REQUIRE(ds.segments.size() == 2);
  CHECK(ds.report.short_segment_points == 1);
  CHECK(ds.segments[1].start_s == 5.0);
}

TEST_CASE("synchronizing twice with the same settings gives the same hash", "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  auto s = f.stream("state", true, {state("depth")});
  f.rows(c, {0, 300, 700, 1000}, {{1.0}, {2.0}, {3.0}, {4.0}});
  f.rows_src(s, {100, 500, 900}, {50, 450, 850}, {{0.0}, {1.0}, {2.0}});
  Dataset a = f.sync(at(10.0));
  Dataset b = f.sync(at(10.0));
  CHECK(a.hash.size() == 64);
  CHECK(a.hash == b.hash);
  CHECK(a.config_json == b.config_json);
  CHECK(f.sync(at(20.0)).hash != a.hash);
  SyncOptions other = at(10.0);
  other.clocks["state"] = Clock::Receive;
  CHECK(f.sync(other).hash != a.hash);
}

TEST_CASE("requested channels keep their order and an unknown one is named with the choices",
          "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x"), control("tau_z")});
  f.rows(c, {0, 100}, {{1.0, 2.0}, {3.0, 4.0}});
  Dataset ds = f.sync(at(10.0, {"tau_z", "control.tau_x"}));
  REQUIRE(ds.channels.size() == 2);
  CHECK(ds.channels[0].name == "tau_z");
  CHECK(ds.channels[1].name == "tau_x");
  CHECK_THROWS_WITH(f.sync(at(10.0, {"depth"})),
                    Catch::Contains("no channel 'depth'") && Catch::Contains("control.tau_x"));
}

TEST_CASE("the source clock is refused for a stream without source times", "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  f.rows(c, {0, 100}, {{1.0}, {2.0}});
  SyncOptions o = at(10.0);
  o.clocks["control"] = Clock::Source;
  CHECK_THROWS_WITH(f.sync(o), Catch::Contains("has no source time"));
  SyncOptions bad = at(10.0);
  bad.offsets_s["nav"] = 0.1;
  CHECK_THROWS_WITH(f.sync(bad), Catch::Contains("no stream 'nav'"));
  CHECK_THROWS_WITH(f.sync(at(0.0)), Catch::Contains("rate"));
}

// Regression (hostile settings): a rate above 1 GHz made the grid search spin for ever (one grid
// nanosecond per billion points), and gaps or offsets beyond int64 nanoseconds wrapped around.
TEST_CASE("settings beyond the nanosecond clock are refused, not wrapped", "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  auto s = f.stream("state", true, {state("depth")});
  f.rows(c, {0, 100, 200}, {{1.0}, {2.0}, {3.0}});
  f.rows_src(s, {0, 100, 200}, {0, 100, 200}, {{1.0}, {2.0}, {3.0}});
  for (double rate : {1e18, 1e308})
    CHECK_THROWS_WITH(f.sync(at(rate)), Catch::Contains("up to 1e9"));
  SyncOptions gap = at(10.0);
  gap.max_gap_s = 1e10;
  CHECK_THROWS_WITH(f.sync(gap), Catch::Contains("maximum gap"));
  for (double offset : {1e10, -1e300}) {
    SyncOptions o = at(10.0);
    o.offsets_s["state"] = offset;
    CHECK_THROWS_WITH(f.sync(o), Catch::Contains("offset of stream 'state'"));
  }
  // Within the option's range but 290 years from the mission's start: refused by the grid.
  SyncOptions far = at(10.0);
  far.offsets_s["state"] = -9.1e9;
  CHECK_THROWS_WITH(f.sync(far), Catch::Contains("146 years"));
  // Far but representable: a clear grid-size error, not a hang.
  SyncOptions wide = at(10.0);
  wide.offsets_s["state"] = 1e9;
  CHECK_THROWS_WITH(f.sync(wide), Catch::Contains("choose a lower --rate"));
}

TEST_CASE("a segment too large for one SQLite value is refused before it is computed",
          "[logger][sync]") {
  // 70 s at 1 MHz: 70 million points, within the grid limit, but 2 channels of them are 1.12 GB,
  // over SQLite's 1 GB value: refused at once, not after filling it and failing to store it.
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  auto s = f.stream("state", false, {state("depth")});
  f.rows(c, {0, 70'000}, {{1.0}, {2.0}});
  f.rows(s, {0, 70'000}, {{1.0}, {2.0}});
  SyncOptions o = at(1e6);
  o.max_gap_s = 100.0;
  CHECK_THROWS_WITH(f.sync(o),
                    Catch::Contains("1.12 GB") && Catch::Contains("choose a lower --rate"));
}

TEST_CASE("a mission whose streams never overlap has no segment and says so", "[logger][sync]") {
  Fixture f;
  auto c = f.stream("control", false, {control("tau_x")});
  auto s = f.stream("state", false, {state("depth")});
  f.rows(c, {0, 500}, {{1.0}, {2.0}});
  f.rows(s, {3000, 3500}, {{1.0}, {2.0}});
  CHECK_THROWS_WITH(f.sync(at(10.0)), Catch::Contains("no segment is left"));
}

// Regression: the cut key was the text "stream|a|b" parsed back, so a stream named "nav|state"
// became a cut on a stream "nav" at a garbage time (undefined behaviour in the parse).
TEST_CASE("stream and channel names holding separators are kept verbatim in cuts",
          "[logger][sync][names]") {
  Fixture f;
  const std::string stream = "nav|state,\"x\"/../<b>\nü";
  const std::string channel = "depth|1,\"m\"";
  auto nav = f.stream("nav", false, {state("depth")});
  auto odd = f.stream(stream, false, {state(channel), angle("heading|2")});
  f.rows(nav, {0, 500, 1000, 1500, 2000, 2500}, {{0.0}, {0.5}, {1.0}, {1.5}, {2.0}, {2.5}});
  // `channel` has no reading from 0.5 to 2.0 s while heading|2 keeps arriving.
  f.rows(odd, {0, 500, 1000, 1500, 2000, 2500},
         {{0.0, 10.0}, {0.5, 11.0}, {kNaN, 12.0}, {kNaN, 13.0}, {2.0, 14.0}, {2.5, 15.0}});
  Dataset ds = f.sync(at(2.0));
  REQUIRE(ds.report.cuts.size() == 1);
  CHECK(ds.report.cuts[0].stream == stream);
  CHECK(ds.report.cuts[0].start_s == 0.5);
  CHECK(ds.report.cuts[0].end_s == 2.0);
  CHECK(ds.report.cuts[0].channels == std::vector<std::string>{channel});
  REQUIRE(ds.segments.size() == 2);

  // Stored and loaded back, the names are still the same strings.
  save_dataset(f.store, f.mission, ds);
  const Dataset loaded = load_dataset(f.store, f.mission, ds.hash);
  REQUIRE(loaded.report.cuts.size() == 1);
  CHECK(loaded.report.cuts[0].stream == stream);
  CHECK(loaded.report.cuts[0].channels == std::vector<std::string>{channel});
  CHECK(loaded.report.streams.at(1).stream == stream);
}

TEST_CASE("two streams' holes at the same times are two cuts, each on its own stream",
          "[logger][sync][names]") {
  Fixture f;
  auto a = f.stream("a|1", false, {state("x")});
  auto b = f.stream("a", false, {state("1|x")});
  f.rows(a, {0, 500, 2000, 2500}, {{0.0}, {0.5}, {2.0}, {2.5}});
  f.rows(b, {0, 500, 2000, 2500}, {{0.0}, {0.5}, {2.0}, {2.5}});
  Dataset ds = f.sync(at(2.0));
  REQUIRE(ds.report.cuts.size() == 2);
  CHECK(ds.report.cuts[0].stream == "a");
  CHECK(ds.report.cuts[1].stream == "a|1");
  CHECK(ds.report.cuts[0].channels.empty());
  CHECK(ds.report.cuts[1].channels.empty());
}
