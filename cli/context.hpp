#pragma once
// State shared by every command: the global options and how to reach the database.
//
// Conventions (docs/cli.md): --db FILE, then ANEMONE_DB, then ./anemone.db. Only the commands
// that bring data in (init, import, record, simulate --mission) create the database; every
// other command needs an existing one and refuses a missing file without creating it, so that
// a mistyped --db is an error rather than an empty database. --json prints exactly one
// document on stdout; progress and logs go to stderr. Exit codes: 0 success, 1 failure
// (one-line reason on stderr), 2 usage error.

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "anemone/logger/store.hpp"
#include "anemone/logger/timeline.hpp"
#include "anemone/schema/database.hpp"

namespace anemone::cli {

struct Context {
  std::string db_flag;  // --db as given, empty when absent
  bool verbose = false;
  bool quiet = false;

  std::filesystem::path db_path() const;
  // Opens (creating and migrating) the database, for the commands that bring data in.
  schema::Database open_db(bool full_sync = false) const;
  // Opens an existing database (read-write, migrated) for every command that works on stored
  // missions. A missing file is not created: throws Error naming the file, where its name came
  // from (--db, ANEMONE_DB or the default) and suggesting `anemone missions`.
  schema::Database open_existing_db() const;

  // Progress and log lines on stderr, unless --quiet.
  void log(const std::string& line) const;
};

// Prints one JSON document on stdout.
void print_json(const nlohmann::json& document);

// A duration for people: "0.35 s" under 10 s, "42 s", "3.5 min", "2.1 h"; "?" when unknown.
std::string duration_text(double seconds);

// Nanoseconds as seconds.
inline double seconds(std::int64_t ns) { return static_cast<double>(ns) * 1e-9; }

// A recorded gap as JSON, times (receive times) in mission seconds on `timeline` (null when a
// replay's timeline cannot place them); `stream` names its stream (the gap's stream_id looked up
// in `streams`, or `unnamed` for a mission-wide gap).
nlohmann::json gap_json(const logger::GapRecord& gap,
                        const std::vector<logger::StreamInfo>& streams,
                        const logger::Timeline& timeline, const std::string& unnamed);

// How a mission's axes were commanded (MissionStore::axis_control) as a JSON array of
// {"axis", "mode", "note"}, in the recorded order; empty when unknown.
nlohmann::json axis_control_json(const std::vector<logger::AxisControl>& axes);

}  // namespace anemone::cli
