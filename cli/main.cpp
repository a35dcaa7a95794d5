// anemone: mission data logger and offline analysis workbench for underwater vehicles.
#include <malloc.h>

#include <cerrno>
#include <csignal>
#include <iostream>

#include "anemone/schema/error.hpp"
#include "anemone/schema/output_file.hpp"
#include "commands.hpp"

// Before the try below only the options are declared, which CLI11 refuses (throws) only for a
// programming error such as a duplicate name: std::terminate is the right end then.
// NOLINTNEXTLINE(bugprone-exception-escape)
int main(int argc, char** argv) {
  // Keep freed memory for reuse instead of returning it to the kernel: the regressions of the
  // ARX baselines and the trainer's buffers allocate and free matrices of a megabyte and more
  // again and again, and glibc's defaults serve each one with a fresh mmap whose pages fault in
  // on first touch (38 % of an ARX fit's time; 0.5 s -> 0.08 s on the Tartan data). Results do
  // not change: only where the memory comes from.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  // A file size limit (ulimit -f) then fails the write with EFBIG, which every writer reports,
  // instead of killing the process without a word.
  std::signal(SIGXFSZ, SIG_IGN);
  using namespace anemone::cli;
  Context ctx;
  CLI::App app{
      "anemone: record underwater-vehicle missions into SQLite, synchronize them, and identify "
      "the vehicle's dynamics with dynamic neural networks.\n"
      "Exit codes: 0 success, 1 failure (reason on stderr), 2 usage error.",
      "anemone"};
  app.set_version_flag("--version", std::string("anemone ") + ANEMONE_VERSION);
  app.option_defaults()->always_capture_default();
  // Global options are accepted before or after the subcommand.
  app.fallthrough();
  app.add_option("--db", ctx.db_flag,
                 "Database file (default: $ANEMONE_DB, then ./anemone.db); created on first use")
      ->envname("")
      ->type_name("FILE");
  app.add_flag("-v,--verbose", ctx.verbose,
               "More log lines on stderr (e.g. every training epoch, not one line per 5 s)");
  app.add_flag("-q,--quiet", ctx.quiet, "No progress or log lines on stderr");
  app.require_subcommand(1);

  register_all_commands(app, ctx);

  try {
    app.parse(argc, argv);
    // What went to standard output must have got there: a full disk, a closed descriptor or a
    // broken pipe (SIGPIPE ignored) would otherwise end in exit 0 with the output cut short.
    errno = 0;
    anemone::schema::flush_standard_output();
  } catch (const CLI::Success& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  } catch (const anemone::Error& e) {
    std::cerr << "anemone: error: " << e.what() << '\n';
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "anemone: error: " << anemone::describe(e) << '\n';
    return 1;
  }
  return 0;
}
