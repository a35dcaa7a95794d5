// predict's files (pipeline.hpp): a controls CSV in, the simulated outputs out.

#include <cmath>
#include <ostream>

#include "anemone/analysis/pipeline.hpp"
#include "anemone/logger/csv.hpp"
#include "anemone/logger/dataset.hpp"
#include "anemone/logger/export.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"

namespace anemone::analysis {

SequenceSet read_controls_csv(const std::string& path, const DatasetSettings& settings,
                              std::vector<std::string>* times) {
  auto reader = logger::CsvReader::from_file(path, path);
  reader.read_header();
  std::vector<std::size_t> columns;
  for (const auto& name : settings.inputs) {
    auto index = reader.column_index(name);
    if (!index) {
      throw Error(path + ": no column '" + name + "' (the model's inputs are needed; " +
                  "the header has: " + reader.header_list() + ")");
    }
    columns.push_back(*index);
  }
  const auto time_column = reader.column_index("time_s");
  std::vector<double> values;
  Index rows = 0;
  while (true) {
    auto status = reader.next();
    if (status == logger::CsvStatus::End) break;
    if (status != logger::CsvStatus::Row) {
      throw Error(path + ": line " + std::to_string(reader.line()) + ": malformed row");
    }
    for (std::size_t c = 0; c < columns.size(); ++c) {
      auto v = parse_double(reader.fields()[columns[c]]);
      if (!v || !std::isfinite(*v)) {
        throw Error(path + ": line " + std::to_string(reader.line()) + ", column " +
                    std::to_string(columns[c] + 1) + ": expected a finite number for " +
                    settings.inputs[c]);
      }
      values.push_back(*v);
    }
    if (time_column && times) times->emplace_back(reader.fields()[*time_column]);
    ++rows;
  }
  if (rows == 0) throw Error(path + ": no rows");
  SequenceSet data;
  data.rate_hz = settings.rate_hz;
  data.inputs.emplace_back(
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          values.data(), rows, static_cast<Index>(columns.size())));
  data.outputs.push_back(Matrix::Zero(rows, static_cast<Index>(settings.outputs.size())));
  data.start_s.push_back(0.0);
  data.mission.emplace_back();
  return data;
}

void write_simulation_csv(std::ostream& out, const DatasetSettings& settings,
                          const SequenceSet& data, const std::vector<Matrix>& predicted,
                          const std::vector<std::string>& times) {
  out << "segment,time_s";
  for (const auto& n : settings.inputs) out << ',' << logger::csv_field(n);
  for (const auto& n : settings.outputs) out << ',' << logger::csv_field(n + "_model");
  out << '\n';
  for (std::size_t s = 0; s < data.segments(); ++s) {
    for (Index k = 0; k < predicted[s].rows(); ++k) {
      out << s << ','
          << (times.empty() ? format_double(logger::grid_time_s(data.start_s[s], data.rate_hz, k))
                            : times[static_cast<std::size_t>(k)]);
      for (Index c = 0; c < data.inputs[s].cols(); ++c) {
        out << ',' << format_double(data.inputs[s](k, c));
      }
      for (Index c = 0; c < predicted[s].cols(); ++c) {
        out << ',' << format_double(predicted[s](k, c));
      }
      out << '\n';
    }
  }
}

}  // namespace anemone::analysis
