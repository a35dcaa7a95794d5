// The model report's input from the mission store: the edge of the library that reads missions
// and model files, through the same pipeline calls as `anemone eval`.
#include <algorithm>
#include <filesystem>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/reports/model_report.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::reports {

ModelReportInput model_report_input(const std::vector<analysis::ModelFile>& models,
                                    const analysis::SequenceSet& data,
                                    const std::vector<double>& horizons_s,
                                    std::optional<double> warmup_s, analysis::Predictor predictor,
                                    double past_s) {
  if (models.empty()) throw Error("a model report needs at least one model");
  const std::vector<analysis::Matrix> output =
      analysis::model_output(models, data, analysis::EvalMode::Simulation, {}, warmup_s);
  ModelReportInput input;
  for (const auto& c : data.input_channels) input.inputs.push_back({c.name, c.unit});
  for (const auto& c : data.output_channels) input.outputs.push_back({c.name, c.unit, c.is_angle});
  for (double horizon : horizons_s) {
    input.evaluations.push_back(analysis::evaluate_output(
        models.front(), data, output, horizon, warmup_s, true, predictor, past_s, &models));
  }
  for (std::size_t s = 0; s < data.segments(); ++s) {
    SegmentTrace trace;
    const auto rows = data.inputs[s].rows();
    trace.time_s.reserve(static_cast<std::size_t>(rows));
    for (Eigen::Index k = 0; k < rows; ++k)
      trace.time_s.push_back(data.start_s[s] + static_cast<double>(k) / data.rate_hz);
    trace.inputs = data.inputs[s];
    trace.measured = data.outputs[s];
    trace.model = output[s];
    input.segments.push_back(std::move(trace));
  }
  return input;
}

ModelReportInput load_model_report(logger::MissionStore& store, const ModelReportRequest& request) {
  if (request.models.empty()) throw Error("a model report needs at least one model file");
  if (request.horizons_s.empty()) throw Error("a model report needs at least one horizon");
  const std::vector<analysis::ModelFile> models = analysis::load_ensemble(request.models);
  const analysis::ModelFile& first = models.front();
  std::vector<std::string> hashes;
  const analysis::SequenceSet data =
      analysis::load_sequences(store, {request.mission}, first.dataset, "", &hashes);
  if (data.segments() == 0) throw Error("mission '" + request.mission + "' has no samples");

  ModelReportInput input = model_report_input(models, data, request.horizons_s, request.warmup_s,
                                              request.predictor, request.past_s);
  const std::string name = std::filesystem::path(request.models.front()).filename().string();
  input.model = models.size() == 1
                    ? name
                    : "ensemble of " + format_int(static_cast<std::int64_t>(models.size())) + " (" +
                          name + ", ...)";
  input.mission = request.mission;
  input.title = "Model " + input.model + " on " + request.mission;
  if (models.size() > 1) {
    std::string files;
    for (const auto& path : request.models)
      files += (files.empty() ? "" : ", ") + std::filesystem::path(path).filename().string();
    input.notes.push_back("The model is the mean output of " +
                          format_int(static_cast<std::int64_t>(models.size())) + " networks (" +
                          files + "); the baselines are the first one's.");
  }
  const auto trained = first.info.value("missions", std::vector<std::string>{});
  const bool held_out = !first.info.value("exclude", nlohmann::json::array()).empty();
  if (!held_out && std::find(trained.begin(), trained.end(), request.mission) != trained.end()) {
    input.notes.push_back("The model was trained on " + request.mission +
                          ": these are training-data figures, not a test.");
  }
  input.provenance = request.provenance;
  for (const auto& hash : hashes)
    input.provenance.dataset_hashes.emplace_back(request.mission, hash);
  return input;
}

}  // namespace anemone::reports
