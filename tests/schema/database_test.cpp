#include <catch2/catch.hpp>

#include "anemone/schema/database.hpp"
#include "anemone/schema/migrations.hpp"
#include "support.hpp"

using anemone::Error;
using anemone::schema::Database;
using anemone::schema::Transaction;

TEST_CASE("a new database is migrated to the current schema version", "[schema]") {
  anemone::test::TempDir dir;
  auto db = Database::open(dir / "a.db");
  CHECK(db.schema_version() == anemone::schema::current_schema_version());
  CHECK(anemone::schema::current_schema_version() >= 1);
  auto s = db.prepare("PRAGMA journal_mode");
  REQUIRE(s.step());
  CHECK(s.column_text(0) == "wal");
  auto fk = db.prepare("PRAGMA foreign_keys");
  REQUIRE(fk.step());
  CHECK(fk.column_int(0) == 1);
}

TEST_CASE("migrations are numbered 1, 2, ... without holes", "[schema]") {
  int expected = 1;
  for (const auto& m : anemone::schema::migrations()) {
    CHECK(m.version == expected);
    CHECK_FALSE(m.sql.empty());
    ++expected;
  }
}

TEST_CASE("a database from a newer version is refused and left untouched", "[schema]") {
  anemone::test::TempDir dir;
  auto path = dir / "future.db";
  {
    auto db = Database::open(path);
    db.exec("PRAGMA user_version = 999");
    db.exec("PRAGMA journal_mode = DELETE");
  }
  auto before = anemone::test::read_file(path);
  try {
    Database::open(path);
    FAIL("opened a database from the future");
  } catch (const Error& e) {
    std::string message = e.what();
    CHECK(message.find("999") != std::string::npos);
    CHECK(message.find(std::to_string(anemone::schema::current_schema_version())) !=
          std::string::npos);
  }
  CHECK(anemone::test::read_file(path) == before);
}

TEST_CASE("a missing database is refused when it may not be created", "[schema]") {
  anemone::test::TempDir dir;
  anemone::schema::OpenOptions options;
  options.create = false;
  CHECK_THROWS_AS(Database::open(dir / "missing.db", options), Error);
  CHECK_FALSE(std::filesystem::exists(dir / "missing.db"));
}

TEST_CASE("a file that is not SQLite is reported as not a database", "[schema]") {
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "junk.db", std::string(8192, 'x'));
  CHECK_THROWS_WITH(Database::open(dir / "junk.db"), Catch::Contains("not an anemone database"));
}

TEST_CASE("a damaged database says so and where to turn", "[schema]") {
  anemone::test::TempDir dir;
  {
    auto db = Database::open(dir / "good.db");
    db.exec("CREATE TABLE t (x BLOB)");
    for (int i = 0; i < 200; ++i) db.exec("INSERT INTO t VALUES (randomblob(1000))");
  }
  const std::string bytes = anemone::test::read_file(dir / "good.db");
  anemone::test::write_file(dir / "half.db", bytes.substr(0, bytes.size() / 2));
  CHECK_THROWS_WITH(
      [&] {
        auto db = Database::open(dir / "half.db");
        db.exec("SELECT count(*), sum(length(x)) FROM t");
        (void)db.integrity_problems();
        auto s = db.prepare("SELECT sum(length(x)) FROM t");
        s.step();
      }(),
      Catch::Contains("malformed") && Catch::Contains("the database file is damaged"));
}

TEST_CASE("an out-of-memory failure is told as such, not as std::bad_alloc", "[schema]") {
  CHECK_THAT(anemone::describe(std::bad_alloc()), Catch::StartsWith("out of memory"));
  CHECK(anemone::describe(Error("plain")) == "plain");
}

TEST_CASE("a transaction rolls back unless committed", "[schema]") {
  auto db = Database::open_memory();
  db.exec("CREATE TABLE t (x INTEGER)");
  {
    Transaction tx(db);
    db.exec("INSERT INTO t VALUES (1)");
  }
  {
    Transaction tx(db);
    db.exec("INSERT INTO t VALUES (2)");
    tx.commit();
  }
  auto s = db.prepare("SELECT group_concat(x) FROM t");
  REQUIRE(s.step());
  CHECK(s.column_text(0) == "2");
}

TEST_CASE("statements bind text, numbers, blobs and nulls", "[schema]") {
  auto db = Database::open_memory();
  db.exec("CREATE TABLE t (a TEXT, b REAL, c INTEGER, d BLOB, e)");
  auto ins = db.prepare("INSERT INTO t VALUES (?, ?, ?, ?, ?)");
  std::byte bytes[3] = {std::byte{1}, std::byte{0}, std::byte{255}};
  ins.bind(1, "it's; DROP TABLE t").bind(2, 0.1).bind(3, std::int64_t{1} << 40);
  ins.bind_blob(4, bytes).bind_null(5).run();
  auto s = db.prepare("SELECT a, b, c, d, e FROM t");
  REQUIRE(s.step());
  CHECK(s.column_text(0) == "it's; DROP TABLE t");
  CHECK(s.column_double(1) == 0.1);
  CHECK(s.column_int(2) == (std::int64_t{1} << 40));
  REQUIRE(s.column_blob(3).size() == 3);
  CHECK(s.column_blob(3)[2] == std::byte{255});
  CHECK(s.is_null(4));
}

TEST_CASE("a constraint violation is reported as a constraint DatabaseError", "[schema]") {
  auto db = Database::open_memory();
  db.exec("CREATE TABLE t (x INTEGER UNIQUE)");
  db.exec("INSERT INTO t VALUES (1)");
  try {
    db.exec("INSERT INTO t VALUES (1)");
    FAIL("no error");
  } catch (const anemone::schema::DatabaseError& e) {
    CHECK(e.is_constraint());
  }
}
