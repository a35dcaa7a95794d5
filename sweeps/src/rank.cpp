#include "anemone/sweeps/rank.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "anemone/schema/error.hpp"

namespace anemone::sweeps {

Direction metric_direction(std::string_view metric) {
  if (metric == "fit_pct") return Direction::HigherIsBetter;
  if (metric == "rmse" || metric == "nrmse" || metric == "max_abs") return Direction::LowerIsBetter;
  throw Error("unknown rank metric '" + std::string(metric) +
              "' (expected fit_pct, rmse, nrmse or max_abs)");
}

bool better(double a, double b, Direction direction) {
  if (std::isnan(b)) return !std::isnan(a);
  if (std::isnan(a)) return false;
  return direction == Direction::HigherIsBetter ? a > b : a < b;
}

double mean_score(const std::vector<double>& values) {
  if (values.empty()) return std::nan("");
  double sum = 0.0;
  for (double v : values) sum += v;  // a NaN makes the sum NaN
  return sum / static_cast<double>(values.size());
}

std::vector<RankedEntry> rank(const std::vector<std::vector<double>>& values, Direction direction) {
  std::vector<RankedEntry> ranked(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) ranked[i] = {i, mean_score(values[i]), 0};
  // Stable: equal scores (and the unranked) keep the order given.
  std::stable_sort(ranked.begin(), ranked.end(), [&](const RankedEntry& a, const RankedEntry& b) {
    return better(a.score, b.score, direction);
  });
  for (std::size_t i = 0; i < ranked.size(); ++i) {
    if (std::isnan(ranked[i].score)) break;  // the unranked are last
    ranked[i].rank = i > 0 && ranked[i].score == ranked[i - 1].score ? ranked[i - 1].rank
                                                                     : static_cast<int>(i) + 1;
  }
  return ranked;
}

}  // namespace anemone::sweeps
