#pragma once
// Helpers shared by the sweep command tests (sweep_test, sweep_merge_test, sweep_mpi_test): a
// command's JSON output, a sweep's results, and every trial's outcome by its key.

#include <catch2/catch.hpp>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "support.hpp"

namespace anemone::test {

// Runs anemone with `args`, requires exit code 0 (its stderr reported otherwise) and parses stdout.
inline nlohmann::json run_json(const std::vector<std::string>& args) {
  auto r = run_anemone(args);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  return nlohmann::json::parse(r.out);
}

// `sweep results [ID] --json` of the database (without an id: its only or latest sweep).
inline nlohmann::json sweep_results(const std::filesystem::path& db, const std::string& id = "") {
  std::vector<std::string> args = {"--db", db.string(), "sweep", "results"};
  if (!id.empty()) args.push_back(id);
  args.push_back("--json");
  return run_json(args);
}

// A trial's outcome: its metrics when done, else the reason it failed (or "").
inline nlohmann::json trial_outcome(const nlohmann::json& trial) {
  return trial["state"] == "done" ? trial["metrics"] : nlohmann::json(trial.value("reason", ""));
}

// Every trial's outcome by trial key: what two runs of one spec must agree on.
inline std::map<std::string, nlohmann::json> metrics_by_key(const nlohmann::json& results) {
  std::map<std::string, nlohmann::json> out;
  for (const auto& t : results["trials"]) out[t["key"]] = trial_outcome(t);
  return out;
}

}  // namespace anemone::test
