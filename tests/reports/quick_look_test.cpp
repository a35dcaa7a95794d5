// The raw quick look (`anemone plot --raw`) on a real SQLite mission store: every stream's samples
// as stored, breaks at recorded gaps and at holes, and a figure that is not blank.
#include <cmath>
#include <vector>

#include <catch2/catch.hpp>

#include "anemone/logger/store.hpp"
#include "anemone/reports/quick_look.hpp"
#include "anemone/reports/render.hpp"
#include "image_checks.hpp"

using namespace anemone;
using namespace anemone::logger;

namespace {

constexpr std::int64_t kSecond = 1'000'000'000;

// A mission with a 10 Hz state stream (depth; a 3 s hole at 20 s that no gap record names) and a
// 20 Hz control stream (tau_x; a recorded 2 s drop at 40 s), 60 s each.
MissionInfo field_day(MissionStore& store) {
  const auto mission = store.create_mission({"field-day", "auv", "lake", "survey", ""});
  const auto state = store.add_stream(
      mission.id, {"nav", "test", false, {{"depth", Role::State, "m", std::nullopt, false}}});
  const auto control = store.add_stream(
      mission.id, {"thrust", "test", false, {{"tau_x", Role::Control, "N", std::nullopt, false}}});
  const std::int64_t t0 = 1'700'000'000 * kSecond;
  SampleBatch nav;
  nav.channels = 1;
  for (int k = 0; k < 600; ++k) {
    if (k >= 200 && k < 230) continue;  // the hole
    nav.add(t0 + k * kSecond / 10, std::nullopt, std::nullopt,
            std::vector<double>{2.0 + std::sin(k * 0.05)});
  }
  SampleBatch thrust;
  thrust.channels = 1;
  for (int k = 0; k < 1200; ++k) {
    if (k >= 800 && k < 840) continue;  // the recorded drop
    thrust.add(t0 + 50'000'000 + k * kSecond / 20, std::nullopt, std::nullopt,
               std::vector<double>{k % 200 < 100 ? 10.0 : -5.0});
  }
  schema::Transaction tx(store.database());
  store.append(state, nav);
  store.append(control, thrust);
  store.add_gap(mission.id, {control, GapKind::Drop, t0 + 40 * kSecond, t0 + 42 * kSecond, 40, ""});
  tx.commit();
  return mission;
}

std::size_t breaks(const reports::Series& series) {
  std::size_t n = 0;
  for (double x : series.x) n += std::isnan(x) ? 1 : 0;
  return n;
}

}  // namespace

TEST_CASE("plot --raw draws every stream as stored, broken at gaps and holes",
          "[reports][quick_look]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  const auto mission = field_day(store);
  const reports::Figure figure = reports::raw_figure(store, mission, {});
  REQUIRE(figure.panels.size() == 2);
  const auto& depth = std::get<reports::XYPlot>(figure.panels[0]);
  const auto& tau = std::get<reports::XYPlot>(figure.panels[1]);
  CHECK(depth.title == "nav.depth");
  CHECK(depth.y.label == "depth");
  CHECK(depth.y.unit == "m");
  CHECK(tau.title == "thrust.tau_x");
  // Every stored sample, no resampling, one break each.
  CHECK(depth.series.front().x.size() == 570 + 1);
  CHECK(breaks(depth.series.front()) == 1);
  CHECK(tau.series.front().x.size() == 1160 + 1);
  CHECK(breaks(tau.series.front()) == 1);
  // Time from the mission's first stored sample, on the receive clock (no source times).
  CHECK(depth.series.front().x.front() == 0.0);
  CHECK(tau.series.front().x.front() == Approx(0.05));
  CHECK(figure.caption.find("1 at recorded gaps, 1 at holes") != std::string::npos);

  const QImage image = test::decode_png(reports::render_png(figure));
  REQUIRE(!image.isNull());
  CHECK(test::ink_fraction(image) > 0.02);
}

TEST_CASE("plot --raw picks channels by name or STREAM.CHANNEL and names the ones it has",
          "[reports][quick_look]") {
  auto db = schema::Database::open_memory();
  MissionStore store(db);
  const auto mission = field_day(store);
  CHECK(reports::raw_figure(store, mission, {"thrust.tau_x"}).panels.size() == 1);
  CHECK(reports::raw_figure(store, mission, {"depth", "tau_x"}).panels.size() == 2);
  CHECK_THROWS_WITH(reports::raw_figure(store, mission, {"speed"}),
                    Catch::Contains("no channel 'speed'") && Catch::Contains("nav.depth"));
}
