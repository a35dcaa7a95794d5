// The one output rule and atomic writer of every file anemone writes (output_file.hpp): a
// replaced file is whole or untouched, no temporary file is left, a FIFO is written in place,
// and a database is never written over.
#include <sys/stat.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "anemone/schema/database.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/output_file.hpp"
#include "support.hpp"

namespace fs = std::filesystem;
using anemone::schema::replace_file;

namespace {

int entries(const fs::path& dir) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

}  // namespace

TEST_CASE("replace_file replaces a file whole, or leaves it untouched and no temporary file",
          "[schema][output]") {
  anemone::test::TempDir dir;
  const fs::path file = dir / "out.csv";
  replace_file(file, "first\n");
  CHECK(anemone::test::read_file(file) == "first\n");
  replace_file(file, [](std::ostream& out) { out << "second\n"; });
  CHECK(anemone::test::read_file(file) == "second\n");
  CHECK(entries(dir.path()) == 1);

  // A writer that fails half way: the old content stays, the half-written temporary is gone.
  CHECK_THROWS_WITH(replace_file(file,
                                 [](std::ostream& out) {
                                   out << "half";
                                   throw std::runtime_error("the writer failed");
                                 }),
                    "the writer failed");
  CHECK(anemone::test::read_file(file) == "second\n");
  CHECK(entries(dir.path()) == 1);

  // A missing folder names the path and the reason.
  CHECK_THROWS_WITH(replace_file(dir / "missing" / "x.csv", "x"),
                    Catch::Contains("cannot write") && Catch::Contains("missing/x.csv") &&
                        Catch::Contains("No such file"));
}

TEST_CASE("replace_file refuses a folder and a database, and writes a FIFO in place",
          "[schema][output]") {
  anemone::test::TempDir dir;
  CHECK_THROWS_WITH(replace_file(dir.path(), "x"), Catch::Contains("is a folder"));
  const fs::path db = dir / "missions.db";
  { auto opened = anemone::schema::Database::open(db); }
  const auto size = fs::file_size(db);
  CHECK_THROWS_AS(replace_file(db, "not a database"), anemone::Error);
  CHECK(fs::file_size(db) == size);

  const fs::path fifo = dir / "pipe";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  std::string got;
  std::thread reader([&] {
    std::ifstream in(fifo);
    got.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  });
  replace_file(fifo, "through the pipe\n");
  reader.join();
  CHECK(got == "through the pipe\n");
  CHECK(fs::is_fifo(fifo));  // not replaced by a regular file
}
