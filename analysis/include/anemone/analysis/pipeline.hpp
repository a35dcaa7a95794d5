#pragma once
// The middle of the pipeline, from a mission store to a trained and evaluated model: what
// `train`, `eval` and `predict` call, and what a sweep trial calls, so that a command and a
// trial can never drift apart (DESIGN.md, Cross-validation and sweeps).
//
//   load_sequences   missions -> synchronized sequences (datasets stored by content hash)
//   exclude_time     drop stretches of mission time (the --exclude option, a fold's held-out
//                    block); a removed stretch splits a segment like a gap
//   make_train_job   `train`'s model options as text (name -> value) -> a typed job; the option
//                    names are the command line's, and a sweep spec's keys
//   new_model        job + training data -> an untrained model file (architecture,
//                    normalization and baselines fitted on that data, provenance)
//   fit_model        trains it (batch or online), resumable from model.state
//   model_output     the free-run (or prediction-mode) output of a model or an ensemble
//   evaluate_output  the evaluation protocol beside the baselines (evaluation.hpp)
//
// Errors: anemone::Error with a message that names the option, mission or file. Threading: no
// shared state; the store is used by the calling thread only.

#include <functional>
#include <iosfwd>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/evaluation.hpp"
#include "anemone/analysis/experiment.hpp"
#include "anemone/analysis/model_file.hpp"
#include "anemone/analysis/network.hpp"
#include "anemone/analysis/online_trainer.hpp"
#include "anemone/logger/store.hpp"

namespace anemone::analysis {

// ---- Data ----

// The sequences of the named missions. With `dataset_hash` the stored dataset is used (one
// mission only); otherwise each mission is synchronized with `settings` and the dataset stored
// (idempotent by content hash). `hashes` receives the dataset hash per mission; `log` a line per
// mission. Errors: no mission, an unknown mission, --dataset with several missions, no rate.
SequenceSet load_sequences(logger::MissionStore& store, const std::vector<std::string>& missions,
                           const DatasetSettings& settings, const std::string& dataset_hash = "",
                           std::vector<std::string>* hashes = nullptr,
                           const std::function<void(const std::string&)>& log = {});

// A stretch of mission time [start_s, end_s) (time_s, seconds from the mission's first stored
// sample) of one mission, or of every mission when `mission` is empty.
struct TimeRange {
  std::string mission;
  double start_s = -std::numeric_limits<double>::infinity();
  double end_s = std::numeric_limits<double>::infinity();
  bool operator==(const TimeRange&) const = default;
};
// "[MISSION=]START:END", START and END in seconds, "-inf" / "inf" allowed, START < END.
TimeRange parse_time_range(std::string_view text);
// The text parse_time_range() reads back exactly (numbers in shortest round-trip form).
std::string to_string(const TimeRange& range);

// `set` without the samples whose time lies in any of `ranges`. Sample k of segment s is at
// logger::grid_time_s(start_s[s], rate_hz, k), the time export writes; what remains of a
// segment keeps its grid (a piece starting at sample k0 starts at that sample's time). Empty
// pieces are dropped.
SequenceSet exclude_time(const SequenceSet& set, const std::vector<TimeRange>& ranges);

// ---- Training ----

// One option of `anemone train` that shapes the model (not --mission, --out, --threads,
// --resume, --format: those do not change what is learned). The sweep spec's [data], [train]
// and [grid] keys are these names.
struct TrainOptionInfo {
  std::string name;           // the long option without its dashes: "P", "train-warmup"
  std::string type_name;      // shown in --help: "INT", "NUMBER", "SECONDS", "LIST", ...
  std::string default_value;  // canonical text; "" where the default depends on other options
  std::string help;
  std::vector<std::string> choices;  // the accepted values, when a fixed set
  bool flag = false;                 // takes no value on the command line ("true" / "false")
  bool repeatable = false;           // given several times; joined by join_option_list
};
const std::vector<TrainOptionInfo>& train_option_table();

// Option values as text: name -> value.
using TrainOptionValues = std::map<std::string, std::string>;

// A list (channel names, sizes, STREAM=CLOCK items) as one option value: the items joined by
// ','; an item holding ',', '"' or spaces at either end is written in double quotes, a quote
// inside doubled, as in CSV. Names are data: any non-empty name round-trips,
// split_option_list(join_option_list(v)) == v. Unquoted items are trimmed of spaces and empty
// ones dropped ("a, b," is {"a", "b"}); Error on an unterminated quote or text after one.
std::string join_option_list(const std::vector<std::string>& items);
std::vector<std::string> split_option_list(std::string_view text);

// `train --epochs auto` runs at least kAutoMinSteps optimizer steps and `--patience auto`
// waits at least kAutoPatienceSteps (docs/engine.md, "Training budget"; the step counts of the
// Cascaded Tanks recipe, bench/cascaded_tanks.sh). Not the defaults: bench/RESULTS.md says why.
constexpr Index kAutoMinSteps = 3000;
constexpr Index kAutoPatienceSteps = 500;

// Budgets that grow with the data (docs/engine.md, "Training budget"): when the command gives
// none of --epochs, --patience and --max-steps and an epoch of the batch trainer's Adam is at
// least kLongDataStepsPerEpoch optimizer steps (long data: about 40,000 samples and more at the
// default window and batch), the run lasts up to kLongDataMinSteps steps and waits
// kLongDataPatienceSteps steps for an improvement, instead of 300 and 40 epochs.
constexpr Index kLongDataStepsPerEpoch = 5;
constexpr Index kLongDataMinSteps = 20000;
constexpr Index kLongDataPatienceSteps = 2000;

// ---- Recipes (docs/engine.md, "Recipes") ----
//
// `train --recipe linear` is the options' own defaults (the linear start); `--recipe poles` the
// linear start with the layers' poles seeded from the linear model (`--layer-poles linear`);
// `--recipe deep` a deeper network from a random start, trained with many small steps (the
// network and schedule of bench/cascaded_tanks.sh, capped at kDeepRecipeMaxSteps optimizer
// steps); `--recipe layers` the layers alone from their random draw, the linear path silent
// (`--linear-outputs none`; not one auto chooses from). A recipe's options apply where none is
// given. `--recipe auto` (the default) is linear
// unless no option of the architecture or the training procedure (kRecipeKeys) is given and the
// horizon is infinite (free run): then choose_recipe() picks, of kRecipes, the one with the
// lowest kRecipeFolds-fold cross-validated error on the training data.
constexpr int kRecipeFolds = 3;
constexpr const char* kRecipes[] = {"linear", "poles", "deep"};  // what auto chooses from
constexpr Index kDeepRecipeMaxSteps = 10000;
// The options --layers replaces (it gives every layer explicitly): given beside it, an error.
constexpr const char* kReplacedByLayers[] = {"hidden", "P", "Q", "input-layer", "output-activation",
                                             "no-bias"};
constexpr const char* kRecipeKeys[] = {"P",
                                       "Q",
                                       "hidden",
                                       "layers",
                                       "input-layer",
                                       "output-activation",
                                       "no-bias",
                                       "trainer",
                                       "init",
                                       "layer-poles",
                                       "linear-outputs",
                                       "initial-state",
                                       "linear-epochs",
                                       "optimizer",
                                       "lr",
                                       "epochs",
                                       "restarts",
                                       "window",
                                       "train-warmup",
                                       "batch-windows",
                                       "val-fraction",
                                       "val-blocks",
                                       "cv-folds",
                                       "patience",
                                       "max-steps",
                                       "clip",
                                       "weight-decay"};

// The options --recipe deep sets, for a network with `outputs` outputs.
TrainOptionValues deep_recipe(std::size_t outputs);

// Whether `given` leaves the recipe to choose_recipe(): --recipe auto (or none), no option of
// kRecipeKeys, and no finite --horizon.
bool recipe_is_auto(const TrainOptionValues& given);

// Every option of the table with its value, the given ones canonicalized (numbers as
// format_double writes them, lists without spaces) and the rest at their defaults, so that two
// spellings of one configuration resolve to the same text (a sweep trial's key hashes it).
// max-gap left out resolves to its rate-dependent default (1 s, at least 3 grid periods).
// Errors name the option: an unknown name, a value that does not parse, `layers` together with
// an option it replaces.
TrainOptionValues resolve_train_options(const TrainOptionValues& given);

// A training run, typed.
struct TrainJob {
  DatasetSettings dataset;         // rate 0: the stored dataset's (train --dataset)
  std::vector<TimeRange> exclude;  // mission time left out of training (train --exclude)
  std::optional<std::string> layers;
  ArchitectureOptions architecture;  // when !layers (inputs/outputs from the dataset's channels)
  double horizon_s = std::numeric_limits<double>::infinity();
  TrainerKind trainer = TrainerKind::Batch;
  OnlineOptions online;
  TrainOptions options;  // horizon in samples is set by new_model() from horizon_s and the rate
  // No --epochs, --patience or --max-steps given: new_model() grows the budget on long data
  // (kLongDataStepsPerEpoch).
  bool grow_budget = false;
};
TrainJob make_train_job(const TrainOptionValues& given);

// The architecture of `job` (--layers, or the --hidden/--P/--Q family), without any data.
NetworkSpec network_spec(const TrainJob& job);

// The untrained model for `job` on `data` (the training sequences in physical units, exclusions
// already applied): its architecture, normalization and baselines fitted on `data`, and its
// provenance (missions, dataset hashes, exclusions, horizon). Refuses a horizon shorter than one
// grid sample, as `eval` does. Fitting the baselines (ARX order selection) costs about a second
// on 10,000 samples: a caller that trains many models on the same `data` may pass the JSON
// baselines_to_json(fit_baselines(data.inputs, data.outputs)) gave for it once.
ModelFile new_model(const TrainJob& job, const SequenceSet& data,
                    const std::vector<std::string>& missions,
                    const std::vector<std::string>& dataset_hashes,
                    const std::string* baselines_json = nullptr);

// Checks that a checkpoint can continue on this data and command (the same dataset hashes and
// exclusions it was trained on, and the same options given to train, --epochs aside, as recorded
// in its info["given_options"] by record_given_options(); Error naming the difference otherwise)
// and returns it ready for fit_model() with `epochs` as its new maximum and `threads` workers.
// A checkpoint without the record (written before it existed) is not compared.
ModelFile resume_model(ModelFile checkpoint, const std::vector<std::string>& dataset_hashes,
                       const std::vector<TimeRange>& exclude, const TrainOptionValues& given,
                       int epochs, int threads);
// Records the options given to train (the command's, before any recipe) in model.info, for
// resume_model() to compare.
void record_given_options(ModelFile& model, const TrainOptionValues& given);

// Warm start (`train --warm-start MODEL`, `anemone retrain`): `model` (new_model()'s, on the new
// training data) starts from `from`'s parameters and normalization instead of a seeded
// initialization, so that before its first step it computes exactly `from`'s function; the
// seed still orders the training windows. Its baselines, provenance and options stay the new
// ones. Error naming both when the architectures differ.
void warm_start(ModelFile& model, const ModelFile& from);
// The options a warm start from `from` trains with: `given` when it names the architecture
// (--recipe, --P, --Q, --hidden, --layers, --input-layer, --output-activation, --no-bias,
// --init: the user chose it); otherwise `given` plus what `from` was trained with where `given`
// is silent (its given options of kRecipeKeys and --recipe, and the recipe --recipe auto chose
// for it), so that a model of any recipe can be warm-started by naming its data alone, with
// --epochs and the other options of the procedure still the command's to change.
TrainOptionValues warm_start_options(const TrainOptionValues& given, const ModelFile& from);

struct TrainCallbacks {
  std::function<void(const std::string&)> log;  // progress lines (online passes)
  // After every epoch (batch) or pass (online; `state` then holds nothing): return false to stop.
  EpochCallback on_epoch;
};

// Trains `model` on `data` with its trainer and options: on return `model.parameters` holds the
// result (batch: the best epoch's), `model.state` the batch trainer's state and `model.info`
// the summary ("summary", and "online" for the online trainer).
TrainSummary fit_model(ModelFile& model, const SequenceSet& data,
                       const TrainCallbacks& callbacks = {});

// ---- Choices by cross-validation that matches deployment (docs/engine.md, "Choices") ----
//
// The folds every choice of train is scored on: whole recordings when the data hold several.
// Leave one mission out when `data` holds at least 2 missions, else one segment out when it holds
// at least 2 segments, else kRecipeFolds consecutive blocks of the samples (counted over the
// segments in order). With more than kMaxGroupFolds groups, kMaxGroupFolds folds of whole groups
// (group g of G in fold g * K / G: neighbours together).
constexpr int kMaxGroupFolds = kMaxSequenceFolds;  // batch_trainer.hpp: the same rule
struct ChoiceFolds {
  std::string kind;                                // "mission", "segment" or "block"
  std::vector<SequenceSet> train;                  // per fold: what the fold trains on
  std::vector<SequenceSet> test;                   // per fold: the segments it is scored on
  std::vector<std::vector<SampleMask>> held;       // per fold and test segment: scored samples
  std::vector<std::vector<std::string>> held_out;  // per fold: the missions (or segments) held
  int folds() const { return static_cast<int>(train.size()); }
};
ChoiceFolds choice_folds(const SequenceSet& data);

// Whether `given` leaves the start of each output to choose_recipe(): --linear-outputs auto
// (not the default: on the Tartan leave-one-file-out folds it made depth 6.7 % worse,
// bench/RESULTS.md "Session 12").
bool start_is_auto(const TrainOptionValues& given);

// What choose_recipe() chose and why.
struct RecipeChoice {
  TrainOptionValues options;  // `given`, with what it chose set ("recipe", "linear-outputs")
  std::string recipe;         // one of kRecipes
  // "recipe" (linear, poles or deep, free run without an architecture), "start" (per output: the
  // linear start or the layers alone), or empty (nothing chosen).
  std::string kind;
  std::string linear_outputs;  // kind "start": the chosen --linear-outputs (all, none, names)
  std::string fold_kind;       // ChoiceFolds::kind
  // Per candidate (kRecipes, or kind "start": linear and layers), in that order: its held-out
  // errors, one per fold, their mean, and per output channel the mean over the folds.
  struct Score {
    std::string recipe;
    std::vector<double> folds;
    double mean = 0.0;
    std::vector<double> outputs;
  };
  std::vector<Score> scores;
  std::vector<std::string> output_names;
  bool interrupted = false;  // a callback stopped it: `options` is not chosen
  bool selected() const { return !scores.empty(); }  // the folds ran
  // Some candidate could not train on some fold (too little data: no window longer than the
  // warm-up, or an error): nothing to compare, so linear, as the options' defaults.
  bool undecided = false;
  double seconds = 0.0;
};

// The choices of train, scored on choice_folds(data): each candidate's model trained,
// normalized and started exactly as `train` would on a fold's training part, and scored on its
// held-out part as `eval` would (free run from the model's initial state with eval's default
// warm-up, anchored windows of the given --horizon): per output channel (RMSE / the channel's
// standard deviation over `data`)^2, their mean over the channels, averaged over the folds.
// - recipe_is_auto(given): of kRecipes the lowest mean wins; a tie keeps the earlier (linear).
// - start_is_auto(given) (--linear-outputs auto): the linear start and the layers alone (--recipe
// layers) are
//   trained on every fold; each output keeps the linear start unless the layers' mean error on it
//   is lower (--linear-outputs all, none or the channels that keep it).
// When a candidate cannot train on a fold (too little data), linear (`undecided`). Otherwise
// returns `given` unchanged. Every choice is seeded (--seed): the same data and options choose the
// same, with any number of `threads`.
RecipeChoice choose_recipe(const TrainOptionValues& given, const SequenceSet& data,
                           const TrainCallbacks& callbacks = {}, int threads = 1);
nlohmann::json recipe_choice_json(const RecipeChoice& choice);
// `job` rebuilt from the chosen options when `choice` selected (its exclusions and threads
// kept); unchanged otherwise.
void apply_recipe(TrainJob& job, const RecipeChoice& choice);

// The normalized trainer sequences of every segment.
std::vector<Sequence> normalized_sequences(const SequenceSet& set, const Normalization& norm);

// The training summary as JSON, as `train --json` prints it (non-finite numbers as null).
nlohmann::json summary_to_json(const TrainSummary& summary);

// ---- Evaluation ----

// The model's free-run output over each segment, in physical units. A model trained with
// --initial-state observer runs the observer over each segment's first `warmup_s` seconds
// (default_warmup_s() when not given; 0: none), samples that evaluate_output() must not score:
// pass it the same warm-up.
std::vector<Matrix> simulate_model(const ModelFile& model, const SequenceSet& data,
                                   std::optional<double> warmup_s = std::nullopt);

// Prediction mode (the paper's first phase): the model adapts online to the measured outputs
// while it steps through the data, each output predicted before the update that uses it. The
// parameters carry over from segment to segment; the filter state restarts at each one.
std::vector<Matrix> predict_online(const ModelFile& model, const SequenceSet& data,
                                   const OnlineOptions& options);

// The output of an ensemble: per segment, the mean over models of their outputs in physical
// units, summed in the order given and then divided by their count. A single model's output is
// returned as it is (bit for bit). outputs[m][s] is model m's output on segment s.
std::vector<Matrix> ensemble_mean(std::vector<std::vector<Matrix>> outputs);

enum class EvalMode { Simulation, Prediction };
EvalMode parse_eval_mode(std::string_view text);  // "simulation" | "prediction"

// The output of `models` (one, or an ensemble) on `data`: simulation or prediction mode.
// `warmup_s` as for simulate_model().
std::vector<Matrix> model_output(const std::vector<ModelFile>& models, const SequenceSet& data,
                                 EvalMode mode, const OnlineOptions& online = {},
                                 std::optional<double> warmup_s = std::nullopt);

// `predict --controls FILE`: a CSV whose header names the model's input channels (`settings`;
// other columns are ignored) and optionally time_s, its rows consecutive samples at the model's
// rate: one segment from 0 s, outputs zero. `times` (when given) receives the time_s column's
// text, row by row (nothing without the column). Error naming the file, line and column.
SequenceSet read_controls_csv(const std::string& path, const DatasetSettings& settings,
                              std::vector<std::string>* times = nullptr);
// predict's CSV: segment,time_s,<input>...,<output>_model... per sample, time_s from `times`
// (a controls file's own, written back unchanged) or, when empty, the grid time of each sample.
void write_simulation_csv(std::ostream& out, const DatasetSettings& settings,
                          const SequenceSet& data, const std::vector<Matrix>& predicted,
                          const std::vector<std::string>& times = {});

// eval's default warm-up: 5 grid samples (the Cascaded Tanks literature skips 5).
double default_warmup_s(double rate_hz);
// "inf" (or "infinity") -> infinity; otherwise a positive number of seconds; Error otherwise.
double parse_horizon(std::string_view text);

// The input-disturbance predictor's re-simulation (evaluation.hpp, WindowSimulator) of
// `models` (one, or an ensemble: the mean of their outputs) on `data` in simulation mode, from
// the states of simulate_model()'s free run with the same `warmup_s`. It copies the models;
// `data` must outlive it.
std::unique_ptr<WindowSimulator> make_window_simulator(
    const std::vector<ModelFile>& models, const SequenceSet& data,
    std::optional<double> warmup_s = std::nullopt);

// The evaluation of `output` (model_output) on `data` at one horizon, beside the baselines of
// the first model. `warmup_s` left out is default_warmup_s().
// `residual_tests` false skips the residual auto- and cross-correlations (the metrics and flags
// are the same either way; a sweep trial stores metrics only).
// `predictor` and `past_s` choose the window predictor (evaluation.hpp, ProtocolOptions). The
// input-disturbance predictor re-simulates the models whose output `output` is: `ensemble`
// (simulation mode), or `first_model` alone when it is null.
EvaluationReport evaluate_output(const ModelFile& first_model, const SequenceSet& data,
                                 const std::vector<Matrix>& output, double horizon_s,
                                 std::optional<double> warmup_s = std::nullopt,
                                 bool residual_tests = true,
                                 Predictor predictor = Predictor::Anchor, double past_s = 0.0,
                                 const std::vector<ModelFile>* ensemble = nullptr);

}  // namespace anemone::analysis
