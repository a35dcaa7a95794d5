// End-to-end tests of init, missions, check and backup through the real binary.
#include <atomic>
#include <cstdlib>
#include <thread>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "anemone/logger/store.hpp"
#include "anemone/schema/database.hpp"
#include "support.hpp"

using namespace anemone;
using anemone::test::run_anemone;

namespace {

void make_mission(const std::filesystem::path& db_path, const std::string& name, int samples) {
  auto db = schema::Database::open(db_path);
  logger::MissionStore store(db);
  auto m = store.create_mission({name, "rov", "pool", "", ""}, logger::MissionState::Closed);
  logger::StreamSpec spec{
      "control", "test", false, {{"tau_x", logger::Role::Control, "N", std::nullopt, false}}};
  auto id = store.add_stream(m.id, spec);
  logger::SampleBatch batch;
  batch.channels = 1;
  for (int i = 0; i < samples; ++i) {
    double v = i;
    batch.add(std::int64_t{1'000'000'000} + i * std::int64_t{20'000'000}, std::nullopt, i,
              std::span<const double>(&v, 1));
  }
  schema::Transaction tx(db);
  store.append(id, batch);
  tx.commit();
}

}  // namespace

TEST_CASE("the global --db option is accepted before and after the subcommand", "[cli][store]") {
  test::TempDir dir;
  auto db = (dir / "a.db").string();
  make_mission(db, "m1", 10);
  auto before = run_anemone({"--db", db, "missions", "--json"});
  auto after = run_anemone({"missions", "--json", "--db", db});
  REQUIRE(before.exit_code == 0);
  REQUIRE(after.exit_code == 0);
  CHECK(before.out == after.out);
  auto j = nlohmann::json::parse(before.out);
  REQUIRE(j["missions"].size() == 1);
  CHECK(j["missions"][0]["name"] == "m1");
}

TEST_CASE("ANEMONE_DB names the database when --db is absent", "[cli][store]") {
  test::TempDir dir;
  auto db = (dir / "env.db").string();
  make_mission(db, "from-env", 3);
  ::setenv("ANEMONE_DB", db.c_str(), 1);
  auto r = run_anemone({"missions", "--json"});
  ::unsetenv("ANEMONE_DB");
  REQUIRE(r.exit_code == 0);
  CHECK(nlohmann::json::parse(r.out)["missions"][0]["name"] == "from-env");
}

TEST_CASE("a mistyped --db is refused by every command on stored missions, and not created",
          "[cli][store]") {
  test::TempDir dir;
  const auto typo = (dir / "campain3.db").string();
  const std::vector<std::vector<std::string>> commands = {
      {"missions"},
      {"missions", "show", "approach"},
      {"missions", "rename", "approach", "b"},
      {"missions", "delete", "approach", "--yes"},
      {"check"},
      {"check", "--recover"},
      {"backup", "--out", (dir / "copy.db").string()},
      {"sync", "--mission", "approach", "--rate", "10"},
      {"export", "--mission", "approach", "--format", "csv", "--out", (dir / "x.csv").string()},
      {"datasets", "--mission", "approach"},
      {"datasets", "delete", "--mission", "approach", "abc", "--yes"}};
  for (auto args : commands) {
    args.insert(args.begin(), {"--db", typo});
    auto r = run_anemone(args);
    INFO(args[2] << (args.size() > 3 ? " " + args[3] : "") << ": " << r.err);
    CHECK(r.exit_code == 1);
    CHECK(r.err.find("no database '" + typo + "' (from --db)") != std::string::npos);
    CHECK(r.err.find("`anemone missions`") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(typo));
  }
  // ANEMONE_DB and the default are named as such.
  ::setenv("ANEMONE_DB", typo.c_str(), 1);
  auto r = run_anemone({"sync", "--mission", "approach", "--rate", "10"});
  ::unsetenv("ANEMONE_DB");
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("(from ANEMONE_DB)") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(typo));
}

TEST_CASE("the commands that bring data in create the database", "[cli][store]") {
  test::TempDir dir;
  const auto db = (dir / "new.db").string();
  auto r = run_anemone(
      {"--db", db, "simulate", "--plan", "approach", "--mission", "a", "--duration", "5"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(std::filesystem::exists(db));
  const auto other = (dir / "init.db").string();
  CHECK(run_anemone({"--db", other, "init"}).exit_code == 0);
  CHECK(std::filesystem::exists(other));
}

TEST_CASE("a usage error exits with code 2", "[cli]") {
  CHECK(run_anemone({"missions", "--no-such-flag"}).exit_code == 2);
  CHECK(run_anemone({}).exit_code == 2);
  auto version = run_anemone({"--version"});
  CHECK(version.exit_code == 0);
  CHECK(version.out.find("anemone") != std::string::npos);
}

TEST_CASE("missions show reports streams with their sample counts", "[cli][store]") {
  test::TempDir dir;
  auto db = (dir / "a.db").string();
  make_mission(db, "m1", 51);
  auto r = run_anemone({"--db", db, "missions", "show", "m1", "--json"});
  REQUIRE(r.exit_code == 0);
  auto j = nlohmann::json::parse(r.out);
  REQUIRE(j["streams"].size() == 1);
  CHECK(j["streams"][0]["name"] == "control");
  CHECK(j["streams"][0]["samples"] == 51);
  CHECK(j["streams"][0]["rate_hz"].get<double>() == Approx(50.0));
  CHECK(j["duration_s"].get<double>() == Approx(1.0));
  auto text = run_anemone({"--db", db, "missions", "show", "m1"});
  CHECK(text.out.find("stream control: 51 samples") != std::string::npos);
}

TEST_CASE("missions rename and delete change the store", "[cli][store]") {
  test::TempDir dir;
  auto db = (dir / "a.db").string();
  make_mission(db, "m1", 5);
  REQUIRE(run_anemone({"--db", db, "missions", "rename", "m1", "m2"}).exit_code == 0);
  CHECK(run_anemone({"--db", db, "missions", "show", "m1"}).exit_code == 1);
  // Without a terminal and without --yes nothing is deleted.
  auto refused = run_anemone({"--db", db, "missions", "delete", "m2"});
  CHECK(refused.exit_code == 1);
  CHECK(run_anemone({"--db", db, "missions", "show", "m2"}).exit_code == 0);
  REQUIRE(run_anemone({"--db", db, "missions", "delete", "m2", "--yes"}).exit_code == 0);
  auto j = nlohmann::json::parse(run_anemone({"--db", db, "missions", "--json"}).out);
  CHECK(j["missions"].empty());
}

TEST_CASE("check reports a sound database and a newer schema is refused", "[cli][store]") {
  test::TempDir dir;
  auto db = (dir / "a.db").string();
  make_mission(db, "m1", 5);
  auto ok = run_anemone({"--db", db, "check", "--json"});
  REQUIRE(ok.exit_code == 0);
  CHECK(nlohmann::json::parse(ok.out)["ok"] == true);
  {
    auto raw = schema::Database::open(db);
    raw.exec("PRAGMA user_version = 77");
  }
  auto newer = run_anemone({"--db", db, "missions"});
  CHECK(newer.exit_code == 1);
  CHECK(newer.err.find("schema version 77") != std::string::npos);
}

// Regression (a hostile-input probe): `backup --out` replaced another database without a word.
TEST_CASE("backup never replaces an existing file unless --force, nor the database itself",
          "[cli][store]") {
  test::TempDir dir;
  const auto scratch = (dir / "scratch.db").string();
  const auto campaign = (dir / "campaign.db").string();
  REQUIRE(run_anemone({"--db", scratch, "init"}).exit_code == 0);
  REQUIRE(run_anemone({"--db", campaign, "init"}).exit_code == 0);
  {
    auto db = schema::Database::open(campaign);
    logger::MissionStore(db).create_mission({"precious", "rov", "pool", "test", ""});
  }
  auto missions = [&] {
    auto db = schema::Database::open(campaign);
    return logger::MissionStore(db).list_missions().size();
  };
  auto r = run_anemone({"--db", scratch, "backup", "--out", campaign});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find(campaign + " exists: not replaced") != std::string::npos);
  CHECK(missions() == 1);
  auto self = run_anemone({"--db", campaign, "backup", "--out", campaign, "--force"});
  CHECK(self.exit_code == 1);
  CHECK(self.err.find("is the database itself") != std::string::npos);
  CHECK(missions() == 1);
  auto directory = run_anemone({"--db", scratch, "backup", "--out", dir.path().string()});
  CHECK(directory.exit_code == 1);
  CHECK(directory.err.find("is a directory") != std::string::npos);
  auto forced = run_anemone({"--db", scratch, "backup", "--out", campaign, "--force"});
  INFO(forced.err);
  CHECK(forced.exit_code == 0);
  CHECK(missions() == 0);
}

TEST_CASE("an empty file or a folder as --db is refused, and the empty file stays empty",
          "[cli][store]") {
  test::TempDir dir;
  const auto empty = dir / "empty.db";
  test::write_file(empty, "");
  for (const char* command : {"missions", "check"}) {
    auto r = run_anemone({"--db", empty.string(), command});
    CHECK(r.exit_code == 1);
    CHECK(r.err.find("is an empty file (0 bytes), not an anemone database") != std::string::npos);
  }
  CHECK(std::filesystem::file_size(empty) == 0);  // it became a whole database before
  auto r = run_anemone({"--db", dir.path().string(), "missions"});
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("is a folder, not a database file") != std::string::npos);
}

TEST_CASE("no output option writes over a database, its journal, or a device node",
          "[cli][store]") {
  test::TempDir dir;
  const auto db = (dir / "campaign.db").string();
  REQUIRE(run_anemone({"--db", db, "-q", "simulate", "--plan", "transit", "--mission", "t",
                       "--duration", "20"})
              .exit_code == 0);
  REQUIRE(run_anemone({"--db", db, "-q", "sync", "--mission", "t", "--rate", "10"}).exit_code == 0);
  const auto model = (dir / "m.model").string();
  REQUIRE(run_anemone({"--db", db, "-q", "train", "--mission", "t", "--rate", "10", "--hidden", "2",
                       "--epochs", "1", "--out", model})
              .exit_code == 0);
  const auto other = (dir / "other.db").string();
  REQUIRE(run_anemone({"--db", other, "init"}).exit_code == 0);
  auto missions = [&] {
    auto d = schema::Database::open(db);
    return logger::MissionStore(d).list_missions().size();
  };
  // Each wrote over the file before (exit 0), losing every mission in it.
  for (const std::string& target : {db, other, db + "-wal"}) {
    for (const std::vector<std::string>& command :
         {std::vector<std::string>{"export", "--mission", "t", "--out", target},
          {"predict", "--model", model, "--mission", "t", "--out", target},
          {"model", "export", model, "--out", target},
          {"eval", "--model", model, "--mission", "t", "--export-predictions", target},
          {"train", "--mission", "t", "--rate", "10", "--hidden", "2", "--epochs", "1", "--out",
           target}}) {
      INFO(command[0] << " onto " << target);
      std::vector<std::string> args = {"--db", db, "-q"};
      args.insert(args.end(), command.begin(), command.end());
      auto r = run_anemone(args);
      CHECK(r.exit_code == 1);
      CHECK((r.err.find("is an SQLite database: not replaced") != std::string::npos ||
             r.err.find("belongs to the database") != std::string::npos));
      CHECK(missions() == 1);
    }
  }
  CHECK(run_anemone({"--db", other, "missions"}).exit_code == 0);
  // A device is written into, not replaced by a regular file (as root, rename would do that).
  auto r = run_anemone({"--db", db, "-q", "export", "--mission", "t", "--out", "/dev/null"});
  CHECK(r.exit_code == 0);
  CHECK(std::filesystem::is_character_file("/dev/null"));
}

TEST_CASE("backup of a damaged database warns that the copy is damaged too", "[cli][store]") {
  test::TempDir dir;
  const auto db = dir / "damaged.db";
  make_mission(db, "m", 20000);
  std::string bytes = test::read_file(db);
  REQUIRE(bytes.size() > 16384);
  for (std::size_t i = bytes.size() / 2; i < bytes.size() / 2 + 4096; ++i) bytes[i] = '\xab';
  test::write_file(db, bytes);
  auto r = run_anemone({"--db", db.string(), "backup", "--out", (dir / "copy.db").string()});
  INFO(r.err);
  CHECK(r.exit_code == 0);  // a copy of a damaged file is still what one salvages from
  CHECK(r.err.find("has ") != std::string::npos);
  CHECK(r.err.find("integrity problem(s)") != std::string::npos);
  auto check = run_anemone({"--db", db.string(), "check"});
  CHECK(check.exit_code == 1);
  // Each problem once, as many as check prints (it said "1 problem(s)" for many lines before).
  std::size_t lines = 0;
  for (std::size_t at = check.out.find("problem: "); at != std::string::npos;
       at = check.out.find("problem: ", at + 1))
    ++lines;
  CHECK(lines > 0);
  CHECK(check.err.find("found " + std::to_string(lines) + " problem(s)") != std::string::npos);
}

TEST_CASE("backup during writes gives a consistent copy", "[cli][store][slow]") {
  test::TempDir dir;
  auto db_path = dir / "live.db";
  make_mission(db_path, "m1", 1);
  std::atomic<bool> stop{false};
  std::atomic<int> batches{0};
  // A writer on its own connection keeps committing batches while the backup runs.
  std::thread writer([&] {
    auto db = schema::Database::open(db_path);
    logger::MissionStore store(db);
    auto m = store.get_mission("m1");
    auto stream = store.streams(m.id).at(0).id;
    int i = 0;
    while (!stop) {
      logger::SampleBatch batch;
      batch.channels = 1;
      for (int k = 0; k < 500; ++k, ++i) {
        double v = i;
        batch.add(std::int64_t{2'000'000'000} + i, std::nullopt, std::nullopt,
                  std::span<const double>(&v, 1));
      }
      schema::Transaction tx(db);
      store.append(stream, batch);
      tx.commit();
      ++batches;
    }
  });
  while (batches < 5) std::this_thread::yield();
  auto copy = dir / "copy.db";
  auto r = run_anemone({"--db", db_path.string(), "backup", "--out", copy.string()});
  stop = true;
  writer.join();
  REQUIRE(r.exit_code == 0);
  auto backup = schema::Database::open(copy);
  CHECK(backup.integrity_problems().empty());
  logger::MissionStore store(backup);
  auto m = store.get_mission("m1");
  auto stream = store.streams(m.id).at(0);
  // Every batch in the copy is whole: 1 initial sample plus a multiple of 500.
  CHECK((stream.samples - 1) % 500 == 0);
  CHECK(stream.samples >= 1 + 5 * 500);
}

TEST_CASE("--db names a file even when spelled like an SQLite special name", "[cli][store]") {
  // ":memory:" and "file:..." are SQLite's own names for an in-memory database and a URI: an
  // import there kept nothing, and "file:x.db" was written but never found again.
  test::TempDir dir;
  const std::string bin = test::anemone_binary().string();
  for (const std::string name : {":memory:", "file:camp.db"}) {
    INFO(name);
    const auto r =
        test::run_program({"sh", "-c",
                           "cd '" + dir.path().string() + "' && '" + bin + "' --db '" + name +
                               "' -q simulate --plan transit --mission m --duration 20 && '" + bin +
                               "' --db '" + name + "' missions"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK(r.out.find("m ") != std::string::npos);
    CHECK(std::filesystem::is_regular_file(dir / name));
  }
}

TEST_CASE("output that cannot reach standard output fails the command", "[cli][store]") {
  test::TempDir dir;
  const auto db = (dir / "a.db").string();
  make_mission(db, "m", 50);
  const std::string bin = test::anemone_binary().string();
  // A full device, and a closed descriptor: exit 1 with the reason, never "wrote N rows".
  for (const std::string redirect : {">/dev/full", ">&-"}) {
    INFO(redirect);
    const auto listed =
        test::run_program({"sh", "-c", "'" + bin + "' --db '" + db + "' missions " + redirect});
    CHECK(listed.exit_code == 1);
    CHECK(listed.err.find("cannot write standard output") != std::string::npos);
    const auto exported = test::run_program(
        {"sh", "-c",
         "'" + bin + "' --db '" + db + "' export --raw --mission m --out - " + redirect});
    CHECK(exported.exit_code == 1);
    CHECK(exported.err.find("cannot write standard output") != std::string::npos);
    CHECK(exported.err.find("wrote") == std::string::npos);
  }
}

TEST_CASE("a file size limit fails a write with a message instead of killing the command",
          "[cli][store]") {
  test::TempDir dir;
  const auto db = (dir / "a.db").string();
  make_mission(db, "m", 20000);
  const auto out = (dir / "raw.csv").string();
  // ulimit -f counts 512-byte blocks (dash and bash): 64 KiB, room for the database's 32 KiB
  // shared-memory file but not for the export (about 500 KB).
  const auto r =
      test::run_program({"sh", "-c",
                         "ulimit -f 128; '" + test::anemone_binary().string() + "' --db '" + db +
                             "' export --raw --mission m --out '" + out + "'"});
  INFO(r.err);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("cannot write " + out) != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(out));
  int files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++files;
  CHECK(files == 1);  // the database alone: no temporary left
}

TEST_CASE("a backup that fails leaves no partial file behind", "[cli][store]") {
  test::TempDir dir;
  const auto db = (dir / "a.db").string();
  make_mission(db, "m", 5000);
  const auto out = (dir / "copy.db").string();
  // 64 KiB (see above): room for the shared-memory file, not for the copy (about 400 KB).
  const auto r = test::run_program({"sh", "-c",
                                    "ulimit -f 128; '" + test::anemone_binary().string() +
                                        "' --db '" + db + "' backup --out '" + out + "'"});
  INFO(r.err);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("backup failed") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(out));
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    const std::string name = e.path().filename().string();
    INFO(name);
    CHECK(name.rfind("a.db", 0) == 0);  // a.db and its -wal / -shm only
  }
}
