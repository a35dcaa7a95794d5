#pragma once
// The one ranking of a sweep's configurations. `sweep results` (text and --json), `report` (the
// sweep report's architecture table), `retrain` (which configurations and which parent trials
// to start from), the transfer table and the demo's summary (the first lines of `sweep results`)
// all rank with these functions, so they print the same numbers:
//
//   direction   fit_pct is higher-better; rmse, nrmse and max_abs are lower-better
//               (metric_direction, the one place that says so).
//   score       a configuration's score is the mean over its done trials (every fold and seed)
//               of its rank value: the rank_by metric at the rank_by horizon, averaged over
//               outputs (results.hpp, rank_value). NaN when it has no done trial or one of them
//               has no number for it; such a configuration is unranked (rank 0, printed "-").
//   order       best score first; equal scores keep the order given (the sweep's order of
//               configurations, as `sweep plan` numbers them); unranked ones last, in that order.
//   ties        competition ranking: equal scores (the same double) share the rank of the first
//               of them and the next score takes its position: "1, 2, 2, 4".
//   ensemble    the seed ensemble's score (the report's Ensemble column, results.hpp's
//               seed_ensemble_scores) is shown beside the score and does not change the rank.
//
// Threading: pure functions. Errors: anemone::Error for an unknown metric name.

#include <cstddef>
#include <string_view>
#include <vector>

namespace anemone::sweeps {

enum class Direction { HigherIsBetter, LowerIsBetter };

// The metrics a sweep ranks by (RankBy::metric): "fit_pct", "rmse", "nrmse", "max_abs".
Direction metric_direction(std::string_view metric);

// Whether `a` is strictly better than `b`: a number beats NaN, NaN beats nothing.
bool better(double a, double b, Direction direction);

// The mean of `values` in their order; NaN when empty or when one of them is NaN.
double mean_score(const std::vector<double>& values);

struct RankedEntry {
  std::size_t index = 0;  // into the `values` given to rank()
  double score = 0.0;     // mean_score of its values
  int rank = 0;           // 1 = best; 0 = unranked (score NaN)
};

// values[i]: the rank values of configuration i's done trials. One entry per configuration,
// best first, ranked as the header says.
std::vector<RankedEntry> rank(const std::vector<std::vector<double>>& values, Direction direction);

}  // namespace anemone::sweeps
