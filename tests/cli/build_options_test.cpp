// What a build without Qt or without MPI (ANEMONE_WITH_QT, ANEMONE_WITH_MPI; tests/CMakeLists.txt
// sets both macros to this build's options, for this file only) says of the commands it lacks,
// through the real binary. In the full build the same commands run and check their own
// arguments instead.
#include <string>

#include <catch2/catch.hpp>

#include "support.hpp"

using anemone::test::run_anemone;

namespace {

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

}  // namespace

TEST_CASE("report and plot say they are not in a build without Qt, and run in one with it",
          "[cli][build]") {
  anemone::test::TempDir dir;
  const std::string db = (dir.path() / "anemone.db").string();
  // plot's own check of --out comes before it opens the database.
  auto plot = run_anemone({"--db", db, "plot", "--mission", "m", "--out", "figure.txt"});
  auto report = run_anemone({"--db", db, "report", "--out", (dir.path() / "r").string()});
  INFO(plot.err);
  INFO(report.err);
#if ANEMONE_WITH_QT
  CHECK(plot.exit_code == 1);
  CHECK(contains(plot.err, "--out figure.txt: give a .png, .svg or .pdf file"));
  CHECK_FALSE(contains(report.err, "not in this build"));
#else
  for (const auto* r : {&plot, &report}) {
    CHECK(r->exit_code == 2);  // a usage error, as the CLI's own refusals
    CHECK(contains(r->err,
                   "not in this build (built without Qt; rebuild with "
                   "-DANEMONE_WITH_QT=ON)"));
    CHECK(r->out.empty());
  }
  CHECK(contains(plot.err, "plot: not in this build"));
  CHECK(contains(report.err, "report: not in this build"));
  // Still listed, with the reason.
  auto help = run_anemone({"--help"});
  CHECK(contains(help.out, "Not in this build (built without Qt)"));
#endif
}

#if !ANEMONE_WITH_MPI
// (With MPI, tests/cli/sweep_mpi_test.cpp runs sweeps under mpirun.)
TEST_CASE("sweep run --mpi says it is not in a build without MPI", "[cli][build]") {
  anemone::test::TempDir dir;
  const std::string db = (dir.path() / "anemone.db").string();
  auto r = run_anemone({"--db", db, "sweep", "run", (dir.path() / "spec.toml").string(), "--mpi"});
  INFO(r.err);
  CHECK(r.exit_code == 2);
  CHECK(contains(r.err,
                 "--mpi: not in this build (built without MPI; rebuild with "
                 "-DANEMONE_WITH_MPI=ON)"));
  CHECK(r.out.empty());
}
#endif
