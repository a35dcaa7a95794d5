#pragma once
// Merging trial stores: the sweeps and trials of another campaign database (one per cluster job,
// one per laptop) brought into this one (`anemone sweep merge OTHER.db ...`).
//
// A sweep is the same sweep in both databases when its id is (the id hashes the canonical spec and
// the dataset hashes), and a trial the same trial when its key is (the key hashes everything that
// determines its numbers), so merging is a union by id and key:
//   added    a finished trial (done or failed) of the other database that is missing here or
//            still pending or running here: copied with its result, curve and model;
//   skipped  a trial this database has already finished, or one the other has not finished (it
//            is linked to the sweep, pending, so that the sweep is whole);
//   refused  a trial computed with another kernel build than the sweep here holds (the builds
//            round differently), or whose model was trained on other dataset hashes than the
//            sweep's; and every trial of a sweep whose spec equals a sweep here but whose datasets
//            differ (the same missions synchronized to other data).
// Merging twice changes nothing. The other database is opened read-only and never modified; one
// transaction per database merged, so a failure leaves this one as it was.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "anemone/schema/database.hpp"

namespace anemone::sweeps {

struct MergedSweep {
  std::string id;
  std::string name;
  bool new_here = false;  // the sweep was not in this database
  std::int64_t added = 0;
  std::int64_t skipped = 0;
  std::int64_t refused = 0;
  std::vector<std::string> reasons;  // why trials were refused, each reason once
};

struct MergeSummary {
  std::string source;
  std::vector<MergedSweep> sweeps;
  std::int64_t added() const;
  std::int64_t skipped() const;
  std::int64_t refused() const;
  nlohmann::json to_json() const;
};

// Merges the sweeps of `other` into `into`. Error: `other` is missing, not an anemone database,
// from a newer schema version, holds no sweeps table, or is the same file as `into`.
MergeSummary merge_database(schema::Database& into, const std::filesystem::path& other);

}  // namespace anemone::sweeps
