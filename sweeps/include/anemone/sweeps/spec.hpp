#pragma once
// A sweep spec: a TOML file naming the missions, the channels, the fixed train options, the grid
// of train options to vary, the cross-validation scheme, the seeds and the evaluation horizons
// (docs/sweeps.md documents every key). The keys of [data] (but `missions` and `import`),
// [train] and [grid] are `anemone train`'s long option names without the dashes
// (analysis::train_option_table()), so that every trial is a command line.
//
// Errors: anemone::Error "FILE: line N: where: what" for an unknown key, a value of the wrong
// type, an unknown option name, a grid over a dataset option, a key the command line does not
// have. Paths in the spec are relative to the spec file; absolute paths are used as given.

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "anemone/analysis/pipeline.hpp"

namespace anemone::sweeps {

// [[data.import]]: imported first when the database has no mission of that name.
struct ImportSpec {
  std::string mission;
  std::filesystem::path mapping;  // resolved against the spec's folder
  std::filesystem::path dir;
};

// One [grid] key: a train option and the values it takes, in the file's order.
struct GridAxis {
  std::string option;
  std::vector<std::string> values;
};

enum class CvScheme { BlockedKFold, LeaveOneMissionOut, TrainTest };
std::string_view to_string(CvScheme scheme);

struct RankBy {
  std::string metric = "nrmse";  // rmse | nrmse | fit_pct | max_abs (fit_pct: higher is better)
  std::string horizon;           // a horizon of [eval]; default: the first
};

// The most trials one sweep holds (a million cheap trials needed about 6 GB to plan).
constexpr std::int64_t kMaxSweepTrials = 100000;

struct SweepSpec {
  std::string name;
  std::filesystem::path path;  // the file read ("" when parsed from text)
  std::string text;            // the file's content

  std::vector<std::string> missions;
  std::vector<ImportSpec> imports;
  analysis::TrainOptionValues fixed;  // [data] dataset options and [train], as written
  std::vector<GridAxis> grid;

  CvScheme scheme = CvScheme::BlockedKFold;
  int folds = 5;
  std::vector<std::uint64_t> seeds = {1};
  bool per_mission = false;
  std::vector<std::string> train_missions;  // train_test
  std::vector<std::string> test_missions;

  std::vector<std::string> horizons = {"inf"};  // canonical: "2", "0.5", "inf"
  std::optional<double> warmup_s;               // eval --warmup; default: eval's
  // eval --predictor and --past (docs/evaluation.md); the default, anchor, keeps every sweep id.
  analysis::Predictor predictor = analysis::Predictor::Anchor;
  double past_s = 0.0;
  RankBy rank_by;

  // [retrain] (written by `anemone retrain`): this sweep retrains configurations of the sweep
  // `retrain_parent`, each trial warm-started from the parent's model of its configuration and
  // seed; `retrain_configurations` are the chosen configurations of [grid] (1-based, in the
  // grid's row-major order, as `sweep run` numbers them), best first. Empty: an ordinary sweep.
  std::string retrain_parent;
  std::vector<int> retrain_configurations;

  // Everything that determines the sweep's trials, keys sorted (the sweep id hashes it).
  nlohmann::json canonical() const;
  // The train options of every configuration: `fixed` plus one value of every grid axis, in
  // row-major order of the axes as written (the last axis varies fastest); with [retrain] only
  // the chosen ones, in their order.
  std::vector<analysis::TrainOptionValues> configurations() const;
  // Every configuration of the grid, [retrain] or not.
  std::vector<analysis::TrainOptionValues> grid_configurations() const;
};

SweepSpec load_sweep_spec(const std::filesystem::path& path);
// `name` appears in error messages; relative paths resolve against `base_dir`.
SweepSpec parse_sweep_spec(const std::string& text, const std::string& name,
                           const std::filesystem::path& base_dir);

// A horizon in seconds as the project writes it: "2", "0.5", "inf".
std::string horizon_text(double horizon_s);

// The train options that set the dataset (every trial of a sweep shares its datasets): they
// belong in [data], once for the whole sweep.
inline constexpr std::array<std::string_view, 5> kDatasetOptions = {"inputs", "outputs", "rate",
                                                                    "clock", "max-gap"};
bool is_dataset_option(std::string_view name);

}  // namespace anemone::sweeps
