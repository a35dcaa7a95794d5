#include "context.hpp"

#include "anemone/schema/numbers.hpp"

#include <cmath>
#include <cstdlib>
#include <iostream>

#include "anemone/schema/error.hpp"

namespace anemone::cli {

std::filesystem::path Context::db_path() const {
  if (!db_flag.empty()) return db_flag;
  if (const char* env = std::getenv("ANEMONE_DB"); env && *env) return env;
  return "anemone.db";
}

schema::Database Context::open_db(bool full_sync) const {
  schema::OpenOptions options;
  options.full_sync = full_sync;
  return schema::Database::open(db_path(), options);
}

schema::Database Context::open_existing_db() const {
  const std::filesystem::path path = db_path();
  if (std::error_code ec; !std::filesystem::exists(path, ec)) {
    const char* env = std::getenv("ANEMONE_DB");
    const char* from = !db_flag.empty() ? "--db" : (env && *env) ? "ANEMONE_DB" : "the default";
    throw Error("no database '" + path.string() + "' (from " + from +
                "); nothing was created. Check the name: `anemone missions` lists the missions "
                "(of ANEMONE_DB or ./anemone.db, or of --db FILE); init, import, record and "
                "simulate --mission create a database");
  }
  if (std::error_code ec; std::filesystem::is_directory(path, ec))
    throw Error(path.string() + " is a folder, not a database file (give --db FILE)");
  if (std::error_code ec;
      std::filesystem::is_regular_file(path, ec) && std::filesystem::file_size(path, ec) == 0) {
    // SQLite takes an empty file for an empty database, and a read-only command then gave it
    // the whole schema (exit 0) as if it had been one.
    throw Error(path.string() +
                " is an empty file (0 bytes), not an anemone database; nothing was written "
                "(`anemone --db " +
                path.string() + " init` makes it one)");
  }
  schema::OpenOptions options;
  options.create = false;
  return schema::Database::open(path, options);
}

void Context::log(const std::string& line) const {
  if (!quiet) std::cerr << line << '\n';
}

std::string duration_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  if (seconds < 1) return format_fixed(seconds, 2) + " s";
  if (seconds < 10) return format_fixed(seconds, 1) + " s";
  if (seconds < 90) return format_fixed(seconds, 0) + " s";
  if (seconds < 5400) return format_fixed(seconds / 60, 1) + " min";
  return format_fixed(seconds / 3600, 1) + " h";
}

void print_json(const nlohmann::json& document) { std::cout << document.dump(2) << '\n'; }

nlohmann::json gap_json(const logger::GapRecord& g, const std::vector<logger::StreamInfo>& streams,
                        const logger::Timeline& timeline, const std::string& unnamed) {
  std::string stream = unnamed;
  for (const auto& info : streams) {
    if (g.stream_id && info.id == *g.stream_id) stream = info.spec.name;
  }
  const auto start = timeline.from_receive(g.start_ns);
  const auto end = timeline.from_receive(g.end_ns);
  auto at = [&](const std::optional<std::int64_t>& t) {
    return t ? nlohmann::json(timeline.seconds(*t)) : nlohmann::json(nullptr);
  };
  return {{"stream", stream},
          {"kind", logger::to_string(g.kind)},
          {"start_s", at(start)},
          {"end_s", at(end)},
          {"duration_s", (start && end) ? nlohmann::json(seconds(*end - *start)) : nullptr},
          {"lost", g.lost},
          {"note", g.note}};
}

nlohmann::json axis_control_json(const std::vector<logger::AxisControl>& axes) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& a : axes) {
    out.push_back({{"axis", a.axis}, {"mode", logger::to_string(a.mode)}, {"note", a.note}});
  }
  return out;
}

}  // namespace anemone::cli
