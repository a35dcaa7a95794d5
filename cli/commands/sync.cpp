// sync, export and datasets: synchronized datasets of a mission (docs/sync.md).
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <iostream>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "anemone/logger/dataset.hpp"
#include "anemone/logger/export.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/schema/numbers.hpp"
#include "commands.hpp"

namespace anemone::cli {
namespace {

using logger::Dataset;

// "STREAM=VALUE" -> (STREAM, VALUE); a malformed value is a usage error (exit 2).
std::pair<std::string, std::string> split_assignment(const std::string& text,
                                                     const std::string& option) {
  const auto eq = text.rfind('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size()) {
    throw CLI::ValidationError(option, text + ": expected STREAM=VALUE");
  }
  return {text.substr(0, eq), text.substr(eq + 1)};
}

nlohmann::json segments_json(const Dataset& ds) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& s : ds.segments) {
    list.push_back(
        {{"start_s", s.start_s}, {"end_s", s.end_s(ds.rate_hz)}, {"samples", s.samples()}});
  }
  return list;
}

nlohmann::json channels_json(const Dataset& ds) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& c : ds.channels) {
    list.push_back({{"name", c.name},
                    {"stream", c.stream},
                    {"role", logger::to_string(c.role)},
                    {"unit", c.unit},
                    {"angle", c.is_angle},
                    {"derived", c.derived}});
  }
  return list;
}

nlohmann::json dataset_json(const Dataset& ds, double max_gap_s) {
  const auto& r = ds.report;
  // The stored report, with each cut's duration added for the reader.
  const auto stored = nlohmann::json::parse(logger::sync_report_json(r));
  const nlohmann::json& clocks = stored.at("streams");
  nlohmann::json cuts = stored.at("cuts");
  for (auto& c : cuts) c["duration_s"] = c["end_s"].get<double>() - c["start_s"].get<double>();
  nlohmann::json j = {{"dataset", ds.hash},
                      {"mission", ds.mission},
                      {"created_at", ds.created_at},
                      {"rate_hz", ds.rate_hz},
                      {"samples", ds.samples()},
                      {"segments", segments_json(ds)},
                      {"channels", channels_json(ds)},
                      {"clocks", clocks},
                      {"cuts", cuts},
                      {"coverage",
                       {{"grid_points_total", r.grid_points_total},
                        {"grid_points_kept", r.grid_points_kept},
                        {"short_segment_points", r.short_segment_points},
                        {"fraction", r.coverage()}}},
                      {"derivative_method", r.derivative_method},
                      {"timeline", stored.at("timeline")},
                      {"timeline_note", stored.at("timeline_note")}};
  if (max_gap_s > 0.0) j["max_gap_s"] = max_gap_s;
  return j;
}

void print_dataset(const Dataset& ds, bool stored_before, double max_gap_s) {
  const auto& r = ds.report;
  std::cout << "dataset " << ds.hash << (stored_before ? " (already stored)" : " (stored)") << '\n'
            << "mission '" << ds.mission << "' at " << format_double(ds.rate_hz)
            << " Hz: " << ds.samples() << " samples in " << ds.segments.size() << " segment(s), "
            << format_fixed(100.0 * r.coverage(), 1) << " % of the " << r.grid_points_total
            << "-point grid\n";
  if (!r.timeline_note.empty()) std::cout << "timeline: " << r.timeline_note << '\n';
  std::cout << "clocks:\n";
  for (const auto& s : r.streams) {
    std::printf("  %-12s %-8s offset %s s%s; %lld rows used, %lld dropped; data %s .. %s s\n",
                s.stream.c_str(), std::string(logger::to_string(s.clock)).c_str(),
                format_fixed(s.offset_s, 4).c_str(), s.offset_estimated ? " (estimated)" : "",
                static_cast<long long>(s.samples_used), static_cast<long long>(s.samples_dropped),
                format_fixed(s.first_s, 3).c_str(), format_fixed(s.last_s, 3).c_str());
    std::cout << "               " << s.notes << '\n';
  }
  std::cout << "cuts (holes longer than " << format_double(max_gap_s) << " s): " << r.cuts.size()
            << '\n';
  for (const auto& c : r.cuts) {
    std::printf("  %-12s %10s .. %10s s  (%s s)%s%s\n", c.stream.c_str(),
                format_fixed(c.start_s, 3).c_str(), format_fixed(c.end_s, 3).c_str(),
                format_fixed(c.end_s - c.start_s, 3).c_str(),
                c.channels.empty() ? "" : " channels ",
                fmt::format("'{}'", fmt::join(c.channels, "', '")).c_str());
  }
  if (r.short_segment_points) {
    std::cout << "dropped " << r.short_segment_points
              << " grid point(s) in segments shorter than 2 samples\n";
  }
  if (!r.derivative_method.empty()) std::cout << "derived rates: " << r.derivative_method << '\n';
  std::cout << "segments:\n";
  std::printf("  %4s %12s %12s %9s\n", "#", "START_S", "END_S", "SAMPLES");
  for (std::size_t i = 0; i < ds.segments.size(); ++i) {
    const auto& s = ds.segments[i];
    std::printf("  %4zu %12s %12s %9lld\n", i, format_fixed(s.start_s, 3).c_str(),
                format_fixed(s.end_s(ds.rate_hz), 3).c_str(), static_cast<long long>(s.samples()));
  }
  std::cout << "total " << ds.samples() << " samples\n";
}

bool confirm(const std::string& question) {
  if (!::isatty(0)) return false;
  std::cerr << question << " [y/N] " << std::flush;
  std::string answer;
  std::getline(std::cin, answer);
  return answer == "y" || answer == "Y" || answer == "yes";
}

void register_sync_commands(CLI::App& app, Context& ctx) {
  // ---- sync ----
  auto* sync = app.add_subcommand(
      "sync",
      "Resample a mission's streams onto a common grid and store the dataset: zero-order hold "
      "for controls, linear interpolation for states (angles unwrapped), per-stream clocks and "
      "offsets, segments split at gaps (docs/sync.md)");
  static std::string mission;
  static double rate = 0.0;
  static std::vector<std::string> clocks, offsets, derive, channels;
  static double max_gap = 1.0;
  static double derive_window = 0.5;
  static bool json = false;
  sync->add_option("--mission", mission, "Mission name")->required();
  sync->add_option("--rate", rate, "Grid rate in Hz (grid times k/rate from the mission start)")
      ->required()
      ->check(kPositiveNumber);
  sync->add_option("--clock", clocks,
                   "STREAM=receive|source (repeatable); default: source where the stream has "
                   "source times, else receive")
      ->type_name("STREAM=CLOCK");
  sync->add_option("--offset", offsets,
                   "STREAM=SECONDS added to the stream's times (repeatable); default: the 5th "
                   "percentile of receive - source for a source-clock stream, else 0")
      ->type_name("STREAM=SECONDS");
  sync->add_option("--max-gap", max_gap,
                   "A hole longer than this in any used stream or channel splits the dataset")
      ->check(kPositiveNumber)
      ->capture_default_str();
  sync->add_option("--derive", derive, "Derived rate channels, e.g. depth_rate,heading_rate")
      ->delimiter(',');
  sync->add_option("--derive-window", derive_window,
                   "Savitzky-Golay window of the derived rates, seconds")
      ->check(kPositiveNumber)
      ->capture_default_str();
  sync->add_option("--channels", channels, "Channels to include (CHANNEL or STREAM.CHANNEL)")
      ->delimiter(',');
  sync->add_flag("--json", json, "Print one JSON document");
  sync->callback([&ctx] {
    logger::SyncOptions o;
    o.rate_hz = rate;
    o.max_gap_s = max_gap;
    o.derive = derive;
    o.derive_window_s = derive_window;
    o.channels = channels;
    for (const auto& c : clocks) {
      auto [stream, value] = split_assignment(c, "--clock");
      if (value != "receive" && value != "source") {
        throw CLI::ValidationError("--clock", c + ": expected STREAM=receive or STREAM=source");
      }
      o.clocks[stream] = logger::parse_clock(value);
    }
    for (const auto& c : offsets) {
      auto [stream, value] = split_assignment(c, "--offset");
      auto seconds = parse_double(value);
      if (!seconds || !std::isfinite(*seconds)) {
        throw CLI::ValidationError("--offset", c + ": expected a number of seconds after '='");
      }
      o.offsets_s[stream] = *seconds;
    }
    auto db = ctx.open_existing_db();
    logger::MissionStore store(db);
    auto m = store.get_mission(mission);
    Dataset ds = logger::synchronize(store, m, o);
    const std::size_t before = logger::list_datasets(store, m).size();
    logger::save_dataset(store, m, ds);
    const bool stored_before = logger::list_datasets(store, m).size() == before;
    if (json) {
      nlohmann::json j = dataset_json(ds, max_gap);
      j["stored"] = stored_before ? "existing" : "new";
      print_json(j);
    } else {
      print_dataset(ds, stored_before, max_gap);
    }
  });

  // ---- export ----
  auto* exp = app.add_subcommand(
      "export",
      "Write a synchronized dataset (the latest unless --dataset) or, with --raw, the raw "
      "samples as CSV: segment, time_s, one column per channel");
  static std::string export_mission, dataset, format = "csv", out;
  static bool raw = false;
  static bool export_json = false;
  exp->add_option("--mission", export_mission, "Mission name")->required();
  exp->add_option("--dataset", dataset, "Dataset hash or unique prefix (default: the latest)");
  exp->add_option("--format", format, "Output format")
      ->check(CLI::IsMember({"csv"}))
      ->capture_default_str();
  exp->add_option("--out", out, "Output file ('-' for standard output)")->required();
  exp->add_flag("--raw", raw, "Export the raw samples (receive time) instead of a dataset");
  exp->add_flag("--json", export_json, "Print one JSON document describing what was written");
  exp->callback([&ctx] {
    if (raw && !dataset.empty()) throw Error("--raw exports raw samples; leave out --dataset");
    if (export_json && out == "-") throw Error("--json needs --out FILE (stdout holds the JSON)");
    auto db = ctx.open_existing_db();
    logger::MissionStore store(db);
    auto m = store.get_mission(export_mission);
    nlohmann::json j = {{"mission", m.meta.name}, {"file", out}, {"format", format}};
    std::int64_t rows = 0;
    if (raw) {
      rows = logger::write_output(
          out, [&](std::ostream& o) { return logger::write_raw_csv(store, m, o); });
      j["raw"] = true;
      ctx.log("wrote " + std::to_string(rows) + " raw sample rows of mission '" + m.meta.name +
              "' to " + out);
    } else {
      Dataset ds = logger::load_dataset(store, m, dataset);
      rows = logger::write_output(
          out, [&](std::ostream& o) { return logger::write_dataset_csv(ds, o); });
      j["raw"] = false;
      j["dataset"] = ds.hash;
      j["segments"] = ds.segments.size();
      ctx.log("wrote " + std::to_string(rows) + " rows of dataset " + ds.hash.substr(0, 12) + " (" +
              std::to_string(ds.segments.size()) + " segments) to " + out);
    }
    j["rows"] = rows;
    if (export_json) print_json(j);
  });

  // ---- datasets ----
  auto* list = app.add_subcommand("datasets", "List (or delete) the datasets of a mission");
  static std::string list_mission;
  static bool list_json = false;
  list->add_option("--mission", list_mission, "Mission name");
  list->add_flag("--json", list_json, "Print one JSON document ({\"datasets\": [...]})");
  list->callback([&ctx, list] {
    if (!list->get_subcommands().empty()) return;
    if (list_mission.empty()) throw CLI::RequiredError("--mission");
    auto db = ctx.open_existing_db();
    logger::MissionStore store(db);
    auto m = store.get_mission(list_mission);
    auto all = logger::list_datasets(store, m);
    if (list_json) {
      nlohmann::json arr = nlohmann::json::array();
      for (const auto& ds : all) {
        nlohmann::json j = dataset_json(ds, 0.0);
        j["config"] = nlohmann::json::parse(ds.config_json);
        arr.push_back(j);
      }
      print_json({{"mission", m.meta.name}, {"datasets", arr}});
      return;
    }
    if (all.empty()) {
      std::cout << "mission '" << m.meta.name << "' has no datasets\n";
      return;
    }
    std::printf("%-16s %-20s %8s %9s %8s %9s  %s\n", "DATASET", "CREATED", "RATE_HZ", "SAMPLES",
                "SEGMENTS", "COVERAGE", "CHANNELS");
    for (const auto& ds : all) {
      std::string names;
      for (const auto& c : ds.channels) names += (names.empty() ? "" : ",") + c.name;
      std::printf("%-16s %-20s %8s %9lld %8zu %8s%%  %s\n", ds.hash.substr(0, 16).c_str(),
                  ds.created_at.c_str(), format_double(ds.rate_hz).c_str(),
                  static_cast<long long>(ds.samples()), ds.segments.size(),
                  format_fixed(100.0 * ds.report.coverage(), 1).c_str(), names.c_str());
    }
  });
  auto* del = list->add_subcommand("delete", "Delete a dataset of the mission");
  static std::string del_hash;
  static bool yes = false;
  del->add_option("HASH", del_hash, "Dataset hash or unique prefix")->required()->check(kNonEmpty);
  del->add_option("--mission", list_mission, "Mission name");
  del->add_flag("-y,--yes", yes, "Do not ask for confirmation");
  del->callback([&ctx] {
    if (list_mission.empty()) throw CLI::RequiredError("--mission");
    auto db = ctx.open_existing_db();
    logger::MissionStore store(db);
    auto m = store.get_mission(list_mission);
    Dataset ds = logger::load_dataset(store, m, del_hash);  // fails clearly before asking
    if (!yes && !confirm("delete dataset " + ds.hash.substr(0, 16) + " of mission '" + m.meta.name +
                         "'?")) {
      throw Error("not deleted: confirm with --yes (or answer y on a terminal)");
    }
    logger::delete_dataset(store, m, ds.hash);
    ctx.log("deleted dataset " + ds.hash);
  });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(30, register_sync_commands);

}  // namespace anemone::cli
