#include <unistd.h>
#include <cmath>
#include <limits>

#include <catch2/catch.hpp>

#include "anemone/logger/lock.hpp"
#include "anemone/logger/store.hpp"
#include "support.hpp"

using namespace anemone;
using namespace anemone::logger;

namespace {

StreamSpec control_stream() {
  StreamSpec s;
  s.name = "control";
  s.source = "test";
  s.channels = {{"tau_x", Role::Control, "N", std::nullopt, false},
                {"tau_z", Role::Control, "N", std::nullopt, false},
                {"tau_N", Role::Control, "N m", std::nullopt, false}};
  return s;
}

StreamSpec state_stream() {
  StreamSpec s;
  s.name = "state";
  s.source = "test";
  s.has_source_time = true;
  s.channels = {{"depth", Role::State, "m", 0.1, false},
                {"heading", Role::State, "deg", 0.5, true}};
  return s;
}

}  // namespace

TEST_CASE("a stored batch reads back exactly, NaN included", "[logger][store]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = store.create_mission({"m1", "rov", "pool", "test", ""});
  auto id = store.add_stream(m.id, state_stream());
  SampleBatch batch;
  batch.channels = 2;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  batch.add(1000, 900, 1, std::vector<double>{1.5, 359.5});
  batch.add(2000, 1900, 2, std::vector<double>{nan, 0.5});
  store.append(id, batch);
  batch.clear();
  batch.add(3000, 2900, 5, std::vector<double>{1.6, 1.0});
  store.append(id, batch);

  SampleBatch back = store.read(id);
  REQUIRE(back.size() == 3);
  CHECK(back.recv_ns == std::vector<std::int64_t>{1000, 2000, 3000});
  CHECK(back.src_ns == std::vector<std::int64_t>{900, 1900, 2900});
  CHECK(back.seq == std::vector<std::int64_t>{1, 2, 5});
  CHECK(back.value(0, 1) == 359.5);
  CHECK(std::isnan(back.value(1, 0)));
  CHECK(back.value(2, 0) == 1.6);

  auto streams = store.streams(m.id);
  REQUIRE(streams.size() == 1);
  CHECK(streams[0].samples == 3);
  CHECK(*streams[0].first_ns == 1000);
  CHECK(*streams[0].last_ns == 3000);
  CHECK(streams[0].spec.channels[1].is_angle);
  CHECK(*streams[0].spec.channels[0].resolution == 0.1);
  CHECK(*store.origin_ns(m.id) == 1000);
}

TEST_CASE("a batch whose shape differs from its stream is refused", "[logger][store]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = store.create_mission({"m1", "", "", "", ""});
  auto id = store.add_stream(m.id, control_stream());
  SampleBatch wrong;
  wrong.channels = 2;
  wrong.add(1, std::nullopt, std::nullopt, std::vector<double>{1, 2});
  CHECK_THROWS_AS(store.append(id, wrong), Error);
  SampleBatch with_source;
  with_source.channels = 3;
  with_source.add(1, 5, std::nullopt, std::vector<double>{1, 2, 3});
  CHECK_THROWS_WITH(store.append(id, with_source), Catch::Contains("source times"));
}

TEST_CASE("mission names are unique and validated", "[logger][store]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  store.create_mission({"a", "", "", "", ""});
  CHECK_THROWS_WITH(store.create_mission({"a", "", "", "", ""}), Catch::Contains("already exists"));
  CHECK_THROWS_AS(store.create_mission({"", "", "", "", ""}), Error);
  CHECK_THROWS_AS(store.create_mission({std::string("nul\0name", 8), "", "", "", ""}), Error);
  // Names are data: a line break, quotes and markup are kept verbatim.
  const std::string odd = "two\nlines 'q' \"x\" <b>|,/..";
  store.create_mission({odd, "", "", "", ""});
  CHECK(store.get_mission(odd).meta.name == odd);
  CHECK_THROWS_WITH(store.get_mission("nope"), Catch::Contains("no mission named 'nope'"));
}

TEST_CASE("renaming keeps the data and refuses a taken name", "[logger][store]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto a = store.create_mission({"a", "", "", "", ""});
  store.create_mission({"b", "", "", "", ""});
  store.add_stream(a.id, control_stream());
  CHECK_THROWS_AS(store.rename_mission("a", "b"), Error);
  store.rename_mission("a", "c");
  auto c = store.get_mission("c");
  CHECK(c.id == a.id);
  CHECK(store.streams(c.id).size() == 1);
  CHECK_FALSE(store.find_mission("a"));
}

TEST_CASE("deleting a mission removes its streams, samples and gaps", "[logger][store]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = store.create_mission({"a", "", "", "", ""});
  auto id = store.add_stream(m.id, control_stream());
  SampleBatch batch;
  batch.channels = 3;
  batch.add(1, std::nullopt, std::nullopt, std::vector<double>{1, 2, 3});
  store.append(id, batch);
  store.add_gap(m.id, {id, GapKind::Drop, 1, 2, 3, "x"});
  store.delete_mission("a");
  for (const char* table : {"streams", "channels", "chunks", "gaps"}) {
    auto s = db.prepare(std::string("SELECT COUNT(*) FROM ") + table);
    REQUIRE(s.step());
    CHECK(s.column_int(0) == 0);
  }
}

TEST_CASE("how each axis was commanded reads back in order, is replaced, and goes with the mission",
          "[logger][store]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  const auto m = store.create_mission({"m", "", "", "", ""});
  CHECK(store.axis_control(m.id).empty());  // unknown until recorded
  store.set_axis_control(m.id, {{"surge", ControlMode::Pilot, "stick"},
                                {"depth", ControlMode::Autopilot, ""},
                                {"heading", ControlMode::OpenLoop, "APRBS"}});
  auto axes = store.axis_control(m.id);
  REQUIRE(axes.size() == 3);
  CHECK(axes[0].axis == "surge");
  CHECK(axes[0].mode == ControlMode::Pilot);
  CHECK(axes[0].note == "stick");
  CHECK(axes[1].axis == "depth");
  CHECK(axes[1].mode == ControlMode::Autopilot);
  CHECK(axes[2].axis == "heading");
  CHECK(axes[2].mode == ControlMode::OpenLoop);
  store.set_axis_control(m.id, {{"depth", ControlMode::OpenLoop, ""}});
  axes = store.axis_control(m.id);
  REQUIRE(axes.size() == 1);
  CHECK(axes[0].mode == ControlMode::OpenLoop);
  CHECK_THROWS_WITH(store.set_axis_control(m.id, {{"depth", ControlMode::Pilot, ""},
                                                  {"depth", ControlMode::Autopilot, ""}}),
                    Catch::Contains("appears twice"));
  CHECK_THROWS_WITH(parse_control_mode("manual"), Catch::Contains("autopilot, pilot or open_loop"));
  store.delete_mission("m");
  auto count = db.prepare("SELECT COUNT(*) FROM axis_control");
  REQUIRE(count.step());
  CHECK(count.column_int(0) == 0);
}

TEST_CASE("a stream declaring a channel twice is refused", "[logger][store]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = store.create_mission({"a", "", "", "", ""});
  StreamSpec s = control_stream();
  s.channels.push_back(s.channels[0]);
  CHECK_THROWS_WITH(store.add_stream(m.id, s), Catch::Contains("twice"));
}

TEST_CASE("a mission lock is exclusive and released with its holder", "[logger][lock]") {
  test::TempDir dir;
  auto db_path = dir / "a.db";
  CHECK_FALSE(MissionLock::holder(db_path, 1));
  {
    MissionLock lock(db_path, 1);
    auto pid = MissionLock::holder(db_path, 1);
    REQUIRE(pid);
    CHECK(*pid == ::getpid());
    CHECK_THROWS_WITH(MissionLock(db_path, 1), Catch::Contains("being recorded"));
    MissionLock other(db_path, 2);  // another mission is independent
  }
  CHECK_FALSE(MissionLock::holder(db_path, 1));
}

TEST_CASE("recovering a mission marks it recovered with an event", "[logger][lock]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  auto m = store.create_mission({"a", "", "", "", ""});
  recover_mission(store, m);
  CHECK(store.get_mission("a").state == MissionState::Recovered);
  auto s = db.prepare("SELECT kind FROM events WHERE mission_id = ?");
  s.bind(1, m.id);
  REQUIRE(s.step());
  CHECK(s.column_text(0) == "recovered");
}
