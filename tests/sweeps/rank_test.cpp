// sweeps::rank, the one ranking of a sweep's configurations: the metric's direction, the mean over
// done trials, competition ranking on ties, the unranked last.
#include <catch2/catch.hpp>
#include <cmath>

#include "anemone/schema/error.hpp"
#include "anemone/sweeps/rank.hpp"

namespace sw = anemone::sweeps;

namespace {

// The ranks of `values`' configurations, in the order given.
std::vector<int> ranks_in_input_order(const std::vector<std::vector<double>>& values,
                                      sw::Direction direction) {
  std::vector<int> out(values.size(), -1);
  for (const auto& e : sw::rank(values, direction)) out[e.index] = e.rank;
  return out;
}

}  // namespace

TEST_CASE("fit_pct ranks higher first and the error metrics lower first", "[sweeps][rank]") {
  CHECK(sw::metric_direction("fit_pct") == sw::Direction::HigherIsBetter);
  for (const char* m : {"rmse", "nrmse", "max_abs"})
    CHECK(sw::metric_direction(m) == sw::Direction::LowerIsBetter);
  CHECK_THROWS_AS(sw::metric_direction("accuracy"), anemone::Error);

  const std::vector<std::vector<double>> values = {{50.0}, {80.0}, {65.0}};
  CHECK(ranks_in_input_order(values, sw::metric_direction("fit_pct")) == std::vector<int>{3, 1, 2});
  CHECK(ranks_in_input_order(values, sw::metric_direction("rmse")) == std::vector<int>{1, 3, 2});
}

TEST_CASE("equal scores share a rank and the next takes its position (1, 2, 2, 4)",
          "[sweeps][rank]") {
  const std::vector<std::vector<double>> values = {{0.1}, {0.3}, {0.2, 0.2}, {0.4, 0.0}, {0.5}};
  const auto ranked = sw::rank(values, sw::Direction::LowerIsBetter);
  REQUIRE(ranked.size() == 5);
  // 0.1 first; 0.2 (index 2) and 0.2 (index 3, the mean of 0.4 and 0) tie, in the order given.
  CHECK(ranked[0].index == 0);
  CHECK(ranked[1].index == 2);
  CHECK(ranked[2].index == 3);
  CHECK(ranked[1].score == ranked[2].score);
  CHECK(ranks_in_input_order(values, sw::Direction::LowerIsBetter) ==
        std::vector<int>{1, 4, 2, 2, 5});
}

TEST_CASE("a configuration without a scored trial is unranked and listed last", "[sweeps][rank]") {
  const double nan = std::nan("");
  const std::vector<std::vector<double>> values = {{}, {70.0, nan}, {60.0}, {90.0}};
  const auto ranked = sw::rank(values, sw::Direction::HigherIsBetter);
  REQUIRE(ranked.size() == 4);
  CHECK(ranked[0].index == 3);
  CHECK(ranked[0].rank == 1);
  CHECK(ranked[1].index == 2);
  CHECK(ranked[1].rank == 2);
  // The unranked keep the order given.
  CHECK(ranked[2].index == 0);
  CHECK(ranked[3].index == 1);
  CHECK(ranked[2].rank == 0);
  CHECK(ranked[3].rank == 0);
  CHECK(std::isnan(ranked[3].score));
}

TEST_CASE("the score is the mean over the done trials", "[sweeps][rank]") {
  CHECK(sw::mean_score({1.0, 2.0, 6.0}) == 3.0);
  CHECK(std::isnan(sw::mean_score({})));
  CHECK(sw::better(1.0, std::nan(""), sw::Direction::LowerIsBetter));
  CHECK_FALSE(sw::better(std::nan(""), 1.0, sw::Direction::HigherIsBetter));
  CHECK_FALSE(sw::better(2.0, 2.0, sw::Direction::HigherIsBetter));
}
