// Dataset storage: saving once per hash, loading by hash prefix or latest, listing, deleting,
// and the accessors the analysis library uses. Real SQLite files in a temporary folder.
#include <catch2/catch.hpp>
#include <chrono>
#include <thread>

#include "anemone/logger/dataset.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/schema/error.hpp"
#include "support.hpp"

using namespace anemone;
using namespace anemone::logger;

namespace {

constexpr std::int64_t kOrigin = 1'000'000'000'000;
constexpr std::int64_t kMs = 1'000'000;

// A mission with a control stream (tau_x) and a state stream (depth, heading) and a 2 s hole in
// the state, so that its datasets have two segments.
MissionInfo make_mission(MissionStore& store, const std::string& name) {
  MissionInfo m = store.create_mission({name, "rov", "pool", "test", ""});
  StreamSpec c{"control", "test", false, {{"tau_x", Role::Control, "N", {}, false}}};
  StreamSpec s{
      "state",
      "test",
      false,
      {{"depth", Role::State, "m", 0.1, false}, {"heading", Role::State, "deg", 0.5, true}}};
  auto cid = store.add_stream(m.id, c);
  auto sid = store.add_stream(m.id, s);
  SampleBatch cb;
  cb.channels = 1;
  for (int i = 0; i <= 60; ++i)
    cb.add(kOrigin + i * 100 * kMs, {}, {}, std::vector<double>{0.1 * i});
  store.append(cid, cb);
  SampleBatch sb;
  sb.channels = 2;
  for (int i : {0, 5, 10, 15, 20, 40, 45, 50, 55, 60}) {
    sb.add(kOrigin + i * 100 * kMs, {}, {}, std::vector<double>{0.01 * i, 355.0 + i});
  }
  store.append(sid, sb);
  return m;
}

SyncOptions at(double rate) {
  SyncOptions o;
  o.rate_hz = rate;
  return o;
}

}  // namespace

TEST_CASE("a saved dataset loads back with the same values, channels, segments and report",
          "[logger][dataset]") {
  test::TempDir dir;
  auto db = schema::Database::open(dir / "a.db");
  MissionStore store(db);
  auto m = make_mission(store, "m");
  SyncOptions o = at(10.0);
  o.derive = {"depth_rate"};
  Dataset ds = synchronize(store, m, o);
  REQUIRE(ds.segments.size() == 2);
  save_dataset(store, m, ds);
  CHECK(ds.id > 0);

  Dataset back = load_dataset(store, m, ds.hash);
  CHECK(back.id == ds.id);
  CHECK(back.hash == ds.hash);
  CHECK(back.mission == "m");
  CHECK(back.rate_hz == 10.0);
  CHECK(back.origin_ns == kOrigin);
  CHECK(back.config_json == ds.config_json);
  CHECK_FALSE(back.created_at.empty());
  REQUIRE(back.channels.size() == 4);
  CHECK(back.channels[0].name == "tau_x");
  CHECK(back.channels[0].role == Role::Control);
  CHECK(back.channels[0].stream == "control");
  CHECK(back.channels[2].is_angle);
  CHECK(back.channels[3].name == "depth_rate");
  CHECK(back.channels[3].derived);
  CHECK(back.channels[3].unit == "m/s");
  REQUIRE(back.segments.size() == 2);
  for (std::size_t i = 0; i < 2; ++i) {
    CHECK(back.segments[i].start_s == ds.segments[i].start_s);
    CHECK(back.segments[i].data == ds.segments[i].data);  // bit for bit
  }
  CHECK(back.segments[1].start_s == 4.0);
  CHECK(back.report.grid_points_kept == ds.report.grid_points_kept);
  REQUIRE(back.report.cuts.size() == 1);
  CHECK(back.report.cuts[0].stream == "state");
  CHECK(back.report.derivative_method == ds.report.derivative_method);
  REQUIRE(back.report.streams.size() == 2);
  CHECK(back.report.streams[1].samples_used == 10);
}

TEST_CASE("the same dataset is stored once", "[logger][dataset]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = make_mission(store, "m");
  Dataset a = synchronize(store, m, at(10.0));
  Dataset b = synchronize(store, m, at(10.0));
  save_dataset(store, m, a);
  save_dataset(store, m, b);
  CHECK(a.id == b.id);
  CHECK(list_datasets(store, m).size() == 1);
  Dataset c = synchronize(store, m, at(5.0));
  save_dataset(store, m, c);
  CHECK(c.id != a.id);
  CHECK(list_datasets(store, m).size() == 2);
}

TEST_CASE("a dataset is found by a hash prefix, and the latest when no hash is given",
          "[logger][dataset]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = make_mission(store, "m");
  Dataset a = synchronize(store, m, at(10.0));
  save_dataset(store, m, a);
  Dataset b = synchronize(store, m, at(4.0));
  save_dataset(store, m, b);
  CHECK(load_dataset(store, m, a.hash.substr(0, 12)).id == a.id);
  CHECK(load_dataset(store, m).id == b.id);
  std::string upper = b.hash.substr(0, 8);
  for (char& ch : upper) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  CHECK(load_dataset(store, m, upper).id == b.id);
  CHECK_THROWS_WITH(load_dataset(store, m, "zz"), Catch::Contains("hexadecimal"));
  std::string missing = a.hash[0] == '0' ? "1" : "0";
  missing += a.hash.substr(1, 10);
  CHECK_THROWS_WITH(load_dataset(store, m, missing), Catch::Contains("has no dataset"));
}

TEST_CASE("a mission without datasets says how to make one", "[logger][dataset]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = make_mission(store, "m");
  CHECK_THROWS_WITH(load_dataset(store, m), Catch::Contains("anemone sync"));
  CHECK(list_datasets(store, m).empty());
}

TEST_CASE("datasets of another mission are not found", "[logger][dataset]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m1 = make_mission(store, "one");
  auto m2 = make_mission(store, "two");
  Dataset a = synchronize(store, m1, at(10.0));
  save_dataset(store, m1, a);
  CHECK_THROWS_AS(load_dataset(store, m2, a.hash), Error);
  // Identical raw data in two missions gives the same hash, stored once per mission.
  Dataset b = synchronize(store, m2, at(10.0));
  CHECK(b.hash == a.hash);
  save_dataset(store, m2, b);
  CHECK(b.id != a.id);
}

TEST_CASE("a listed dataset has its segment sizes but no values", "[logger][dataset]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = make_mission(store, "m");
  Dataset a = synchronize(store, m, at(10.0));
  save_dataset(store, m, a);
  auto list = list_datasets(store, m);
  REQUIRE(list.size() == 1);
  CHECK(list[0].samples() == a.samples());
  REQUIRE(list[0].segments.size() == a.segments.size());
  CHECK(list[0].segments[1].end_s(10.0) == a.segments[1].end_s(10.0));
  CHECK(list[0].segments[0].data.cols() == 0);
  CHECK_THROWS_WITH(list[0].columns(list[0].segments[0], {"tau_x"}), Catch::Contains("load it"));
}

TEST_CASE("deleting a dataset removes it and its segments", "[logger][dataset]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = make_mission(store, "m");
  Dataset a = synchronize(store, m, at(10.0));
  save_dataset(store, m, a);
  delete_dataset(store, m, a.hash.substr(0, 6));
  CHECK(list_datasets(store, m).empty());
  auto s = db.prepare("SELECT COUNT(*) FROM dataset_segments");
  s.step();
  CHECK(s.column_int(0) == 0);
  CHECK_THROWS_AS(delete_dataset(store, m, a.hash), Error);
}

TEST_CASE("deleting a mission deletes its datasets", "[logger][dataset]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = make_mission(store, "m");
  Dataset a = synchronize(store, m, at(10.0));
  save_dataset(store, m, a);
  store.delete_mission("m");
  auto s = db.prepare(
      "SELECT (SELECT COUNT(*) FROM datasets) + (SELECT COUNT(*) FROM dataset_segments)");
  s.step();
  CHECK(s.column_int(0) == 0);
}

TEST_CASE("columns returns the named channels of a segment in the order asked",
          "[logger][dataset]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = make_mission(store, "m");
  Dataset ds = synchronize(store, m, at(10.0));
  const Segment& seg = ds.segments[0];
  Eigen::MatrixXd x = ds.columns(seg, {"heading", "tau_x"});
  REQUIRE(x.cols() == 2);
  REQUIRE(x.rows() == seg.samples());
  CHECK(x(3, 0) == Approx(358.0));  // heading = 355 + 10 t, t = 0.3 s
  CHECK(x(3, 1) == Approx(0.3));    // tau_x = t held: 0.1 * 3
  CHECK(ds.time_s(seg, 3) == 0.3);
  CHECK_THROWS_WITH(ds.channel_index("psi"), Catch::Contains("tau_x, depth, heading"));
}

TEST_CASE("a dataset of a mission deleted while it was computed is not stored under another",
          "[logger][dataset]") {
  test::TempDir dir;
  auto db = schema::Database::open(dir / "a.db");
  MissionStore store(db);
  const auto gone = make_mission(store, "long");
  Dataset ds = synchronize(store, gone, at(10.0));
  // Meanwhile another process deletes the mission and creates one, which gets the freed id.
  store.delete_mission("long");
  std::this_thread::sleep_for(std::chrono::milliseconds(5));  // creation times differ
  const auto other = make_mission(store, "other");
  REQUIRE(other.id == gone.id);
  const std::size_t before = list_datasets(store, other).size();
  CHECK_THROWS_WITH(save_dataset(store, gone, ds), Catch::Contains("mission 'long' was deleted") &&
                                                       Catch::Contains("nothing stored"));
  CHECK(list_datasets(store, other).size() == before);
  // The same mission renamed meanwhile keeps its dataset.
  Dataset again = synchronize(store, other, at(10.0));
  store.rename_mission("other", "renamed");
  save_dataset(store, other, again);
  CHECK(list_datasets(store, store.get_mission("renamed")).size() == before + 1);
}
