// init, missions (list, show, rename, delete), check, backup.
#include <unistd.h>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "anemone/logger/lock.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/logger/timeline.hpp"
#include "anemone/schema/clock.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/sweeps/results.hpp"
#include "anemone/sweeps/store.hpp"
#include "commands.hpp"

namespace anemone::cli {
namespace {

using logger::MissionStore;

// Durations, spans and rates count on the mission's timeline (logger/timeline.hpp): the receive
// clock, or a replay's source clock; `start` is always when the first sample was received.
nlohmann::json mission_json(MissionStore& store, const logger::MissionInfo& m,
                            const logger::Timeline& timeline) {
  auto origin = store.origin_ns(m.id);
  nlohmann::json j = {{"name", m.meta.name},        {"vehicle", m.meta.vehicle},
                      {"site", m.meta.site},        {"task", m.meta.task},
                      {"notes", m.meta.notes},      {"state", logger::to_string(m.state)},
                      {"created_at", m.created_at}, {"closed_at", nullptr}};
  if (m.closed_at) j["closed_at"] = *m.closed_at;
  std::int64_t samples = 0;
  std::optional<std::int64_t> last;
  for (const auto& s : store.streams(m.id)) samples += s.samples;
  for (const auto& span : timeline.streams) {
    last = last ? std::max(*last, span.last_ns) : span.last_ns;
  }
  j["samples"] = samples;
  j["start"] = origin ? nlohmann::json(iso8601_from_ns(*origin)) : nlohmann::json(nullptr);
  j["duration_s"] = last ? timeline.seconds(*last) : 0.0;
  j["timeline"] = logger::to_string(timeline.clock);
  if (!timeline.note.empty()) j["timeline_note"] = timeline.note;
  // How each axis was commanded (the simulator records it; empty: unknown).
  j["axis_control"] = axis_control_json(store.axis_control(m.id));
  return j;
}

void list_missions(Context& ctx, bool json) {
  auto db = ctx.open_existing_db();
  MissionStore store(db);
  nlohmann::json list = nlohmann::json::array();
  for (const auto& m : store.list_missions()) {
    list.push_back(mission_json(store, m, logger::mission_timeline(store, m)));
  }
  if (json) {
    print_json({{"missions", list}});
    return;
  }
  if (list.empty()) {
    std::cout << "no missions in " << db.path().string() << '\n';
    return;
  }
  std::printf("%-24s %-10s %10s %10s  %s\n", "NAME", "STATE", "SAMPLES", "DURATION", "VEHICLE");
  for (const auto& m : list) {
    std::printf("%-24s %-10s %10lld %9ss  %s\n", m["name"].get<std::string>().c_str(),
                m["state"].get<std::string>().c_str(),
                static_cast<long long>(m["samples"].get<std::int64_t>()),
                format_fixed(m["duration_s"].get<double>(), 1).c_str(),
                m["vehicle"].get<std::string>().c_str());
  }
}

void show_mission(Context& ctx, const std::string& name, bool json) {
  auto db = ctx.open_existing_db();
  MissionStore store(db);
  auto m = store.get_mission(name);
  const logger::Timeline timeline = logger::mission_timeline(store, m);
  nlohmann::json j = mission_json(store, m, timeline);
  nlohmann::json streams = nlohmann::json::array();
  auto stream_list = store.streams(m.id);
  for (const auto& s : stream_list) {
    nlohmann::json channels = nlohmann::json::array();
    for (const auto& c : s.spec.channels) {
      channels.push_back({{"name", c.name},
                          {"role", logger::to_string(c.role)},
                          {"unit", c.unit},
                          {"resolution", c.resolution ? nlohmann::json(*c.resolution) : nullptr},
                          {"angle", c.is_angle}});
    }
    const auto on_timeline = timeline.span(s.id);
    const double span = on_timeline ? seconds(on_timeline->last_ns - on_timeline->first_ns) : 0.0;
    nlohmann::json entry = {
        {"name", s.spec.name},
        {"source", s.spec.source},
        {"source_time", s.spec.has_source_time},
        {"samples", s.samples},
        {"channels", channels},
        {"start_s", on_timeline ? timeline.seconds(on_timeline->first_ns) : 0.0},
        {"end_s", on_timeline ? timeline.seconds(on_timeline->last_ns) : 0.0},
        {"rate_hz", span > 0 ? static_cast<double>(s.samples - 1) / span : 0.0}};
    streams.push_back(entry);
  }
  j["streams"] = streams;
  nlohmann::json gaps = nlohmann::json::array();
  for (const auto& g : store.gaps(m.id)) {
    gaps.push_back(gap_json(g, stream_list, timeline, "(all)"));
  }
  j["gaps"] = gaps;
  nlohmann::json imports = nlohmann::json::array();
  for (const auto& r : store.imports(m.id)) {
    imports.push_back({{"stream", r.stream_name},
                       {"file", r.file_name},
                       {"sha256", r.sha256},
                       {"rows", r.rows},
                       {"skipped", r.skipped}});
  }
  j["imports"] = imports;
  if (json) {
    print_json(j);
    return;
  }
  std::cout << "mission " << m.meta.name << " (" << logger::to_string(m.state) << ")\n";
  if (!m.meta.vehicle.empty()) std::cout << "  vehicle: " << m.meta.vehicle << '\n';
  if (!m.meta.site.empty()) std::cout << "  site:    " << m.meta.site << '\n';
  if (!m.meta.task.empty()) std::cout << "  task:    " << m.meta.task << '\n';
  std::cout << "  created: " << m.created_at << '\n';
  if (!j["start"].is_null()) std::cout << "  start:   " << j["start"].get<std::string>() << '\n';
  std::cout << "  duration: " << format_fixed(j["duration_s"].get<double>(), 2) << " s\n";
  if (!timeline.note.empty()) std::cout << "  timeline: " << timeline.note << '\n';
  for (const auto& a : j["axis_control"]) {
    std::cout << "  axis " << a["axis"].get<std::string>() << ": " << a["mode"].get<std::string>();
    if (!a["note"].get<std::string>().empty())
      std::cout << " (" << a["note"].get<std::string>() << ")";
    std::cout << '\n';
  }
  for (const auto& s : streams) {
    std::cout << "  stream " << s["name"].get<std::string>() << ": "
              << s["samples"].get<std::int64_t>() << " samples, "
              << format_fixed(s["start_s"].get<double>(), 2) << " to "
              << format_fixed(s["end_s"].get<double>(), 2) << " s, "
              << format_fixed(s["rate_hz"].get<double>(), 2) << " Hz, clock "
              << (s["source_time"].get<bool>() ? "receive + source" : "receive") << '\n';
    for (const auto& c : s["channels"]) {
      std::cout << "    " << c["name"].get<std::string>() << " [" << c["unit"].get<std::string>()
                << "] " << c["role"].get<std::string>();
      if (!c["resolution"].is_null()) {
        std::cout << ", resolution " << format_double(c["resolution"].get<double>());
      }
      if (c["angle"].get<bool>()) std::cout << ", angle";
      std::cout << '\n';
    }
  }
  std::cout << "  gaps: " << gaps.size() << '\n';
  for (const auto& g : gaps) {
    std::cout << "    " << g["stream"].get<std::string>() << " " << g["kind"].get<std::string>();
    if (!g["start_s"].is_null()) {
      std::cout << " at " << format_fixed(g["start_s"].get<double>(), 2) << " s for "
                << format_fixed(g["duration_s"].get<double>(), 3) << " s";
    }
    if (g["lost"].get<std::int64_t>() > 0) {
      std::cout << ", " << g["lost"].get<std::int64_t>() << " samples lost";
    }
    std::cout << '\n';
  }
  if (!imports.empty()) std::cout << "  imported files: " << imports.size() << '\n';
}

bool confirm(const std::string& question) {
  if (!isatty(STDIN_FILENO)) return false;
  std::cerr << question << " [y/N] " << std::flush;
  std::string answer;
  std::getline(std::cin, answer);
  return answer == "y" || answer == "Y" || answer == "yes";
}

void register_store_commands(CLI::App& app, Context& ctx) {
  auto* init = app.add_subcommand("init", "Create (or migrate) the database");
  init->callback([&ctx] {
    auto db = ctx.open_db();
    ctx.log("database " + db.path().string() + " at schema version " +
            std::to_string(db.schema_version()));
  });

  auto* missions = app.add_subcommand("missions", "List, show, rename and delete missions");
  static bool json = false;
  missions->add_flag("--json", json, "Print one JSON document ({\"missions\": [...]})");
  missions->callback([&ctx, missions] {
    if (missions->get_subcommands().empty()) list_missions(ctx, json);
  });

  auto* show =
      missions->add_subcommand("show", "Streams, channels, counts, time span, rates, gaps");
  static std::string show_name;
  show->add_option("NAME", show_name, "Mission name")->required();
  show->add_flag("--json", json, "Print one JSON document");
  show->callback([&ctx] { show_mission(ctx, show_name, json); });

  auto* rename = missions->add_subcommand("rename", "Rename a mission");
  static std::string old_name, new_name;
  rename->add_option("OLD", old_name, "Current name")->required();
  rename->add_option("NEW", new_name, "New name")->required();
  rename->callback([&ctx] {
    auto db = ctx.open_existing_db();
    logger::MissionStore(db).rename_mission(old_name, new_name);
    ctx.log("renamed mission '" + old_name + "' to '" + new_name + "'");
  });

  auto* del = missions->add_subcommand("delete", "Delete a mission and all data derived from it");
  static std::string del_name;
  static bool yes = false;
  del->add_option("NAME", del_name, "Mission name")->required();
  del->add_flag("-y,--yes", yes, "Do not ask for confirmation");
  del->callback([&ctx] {
    auto db = ctx.open_existing_db();
    logger::MissionStore store(db);
    const logger::MissionInfo mission = store.get_mission(del_name);  // fails before asking
    // A live recorder holds the mission's lock: deleting under it lost every sample it had and
    // would commit (found by a hostile-input probe). Held until the delete is done.
    const logger::MissionLock lock(db.path(), mission.id);
    // A sweep training on the mission in another process would finish on data that is gone,
    // and its report fail: refused like a live recorder.
    sweeps::TrialStore trials(db);
    for (const auto& sweep : trials.list_sweeps()) {
      const std::int64_t live = trials.live(sweep.id);
      if (live == 0) continue;
      const auto names = sweeps::current_mission_names(db, sweep);
      if (std::any_of(names.begin(), names.end(),
                      [](const auto& n) { return n.first == del_name || n.second == del_name; })) {
        throw Error("mission '" + del_name + "' is used by sweep " + sweep.id + ", which has " +
                    std::to_string(live) +
                    " trial(s) running in another process: stop that run first (sweep cancel " +
                    sweep.id + "), then delete; nothing was deleted");
      }
    }
    if (!yes && !confirm("delete mission '" + del_name + "' and all its data?")) {
      throw Error("not deleted: confirm with --yes (or answer y on a terminal)");
    }
    store.delete_mission(del_name);
    ctx.log("deleted mission '" + del_name + "'");
  });

  auto* check = app.add_subcommand(
      "check",
      "Integrity check of the database; --recover closes missions left 'recording' by a "
      "recorder that died (only those whose lock nobody holds)");
  static bool recover = false;
  static bool check_json = false;
  check->add_flag("--recover", recover, "Close dead recordings as 'recovered'");
  check->add_flag("--json", check_json, "Print one JSON document");
  check->callback([&ctx] {
    auto db = ctx.open_existing_db();
    auto problems = db.integrity_problems();
    logger::MissionStore store(db);
    nlohmann::json recovered = nlohmann::json::array();
    nlohmann::json live = nlohmann::json::array();
    for (const auto& m : store.list_missions()) {
      if (m.state != logger::MissionState::Recording) continue;
      auto holder = logger::MissionLock::holder(db.path(), m.id);
      if (holder) {
        live.push_back({{"mission", m.meta.name}, {"pid", *holder}});
        continue;
      }
      if (recover) {
        logger::recover_mission(store, m);
        recovered.push_back(m.meta.name);
      } else {
        live.push_back({{"mission", m.meta.name}, {"pid", nullptr}});
      }
    }
    if (check_json) {
      print_json({{"ok", problems.empty()},
                  {"problems", problems},
                  {"recovered", recovered},
                  {"recording", live}});
    } else {
      for (const auto& p : problems) std::cout << "problem: " << p << '\n';
      for (const auto& r : recovered) {
        std::cout << "recovered mission " << r.get<std::string>() << '\n';
      }
      for (const auto& l : live) {
        if (l["pid"].is_null()) {
          std::cout << "mission " << l["mission"].get<std::string>()
                    << " is still 'recording' and its recorder is gone: run `anemone check "
                       "--recover`\n";
        } else {
          std::cout << "mission " << l["mission"].get<std::string>() << " is being recorded by pid "
                    << l["pid"].get<long long>() << '\n';
        }
      }
      if (problems.empty()) std::cout << "integrity: ok\n";
    }
    if (!problems.empty()) {
      throw Error("integrity check found " + std::to_string(problems.size()) + " problem(s)");
    }
  });

  auto* backup = app.add_subcommand(
      "backup", "Consistent copy of the database (SQLite online backup; safe while recording)");
  static std::string out;
  static bool force = false;
  backup->add_option("--out", out, "Destination file (not an existing one unless --force)")
      ->required()
      ->type_name("FILE");
  backup->add_flag("--force", force, "Replace an existing destination file");
  backup->callback([&ctx] {
    auto db = ctx.open_existing_db();
    std::error_code ec;
    if (std::filesystem::is_directory(out, ec)) {
      throw Error(out + " is a directory: give the backup's file name");
    }
    if (std::filesystem::exists(out, ec)) {
      if (std::filesystem::equivalent(out, db.path(), ec)) {
        throw Error(out + " is the database itself: give another file");
      }
      if (!force) {
        throw Error(out + " exists: not replaced (give another file, or --force to replace it)");
      }
    }
    db.backup_to(out);
    ctx.log("backed up " + db.path().string() + " to " + out);
    // The copy is page for page the database's: damage comes with it. Said, not refused (a
    // copy of a damaged file is still what one salvages from).
    std::vector<std::string> problems;
    try {
      auto copy = schema::Database::open(out, {.create = false, .read_only = true});
      problems = copy.integrity_problems();
    } catch (const Error& e) {
      problems = {e.what()};
    }
    if (!problems.empty()) {
      std::cerr << "anemone: warning: the copy, like " << db.path().string() << ", has "
                << problems.size() << " integrity problem(s) (the first: " << problems.front()
                << "); `anemone check` lists them\n";
    }
  });
}

}  // namespace

ANEMONE_REGISTER_COMMANDS(10, register_store_commands);

}  // namespace anemone::cli
