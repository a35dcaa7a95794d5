#pragma once
// Shared helpers for the test suites: temporary directories, the real-data folder, running the
// built `anemone` binary.

#include <filesystem>
#include <locale>
#include <string>
#include <vector>

namespace anemone::test {

// Runs Catch2 on the command line (catch_impl.cpp): what both mains return.
int run_catch(int argc, char** argv);

// A fresh directory removed (recursively) on destruction, unless ANEMONE_KEEP_TEST_DIRS is set
// (to look at what a test wrote: rendered reports, databases).
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// ../shared/data (or $ANEMONE_DATA_DIR). Data tests only run when it exists.
std::filesystem::path data_dir();
// ../shared/test-vectors (or $ANEMONE_TEST_VECTORS).
std::filesystem::path test_vectors_dir();
// The project's source tree (for sample_missions/ files).
std::filesystem::path source_dir();
// The built anemone binary.
std::filesystem::path anemone_binary();

struct RunResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// Runs the anemone binary with `args` (no shell), capturing stdout and stderr.
RunResult run_anemone(const std::vector<std::string>& args);
// Runs `argv` (argv[0] looked up on PATH, no shell), capturing stdout and stderr; stdin is
// /dev/null. Killed by a signal: exit_code 128 + the signal.
RunResult run_program(const std::vector<std::string>& argv);

// Switches the C locale (setlocale(LC_ALL)) and the global C++ locale to one that writes decimal
// commas (pl_PL.UTF-8, else de_DE.UTF-8) for its lifetime, and restores both on destruction: what
// Qt's setlocale(LC_ALL, "") does on a machine set up in Polish or German. active() is false when
// no such locale is installed; tests then fail rather than run under "C" (scripts/setup.sh
// generates pl_PL.UTF-8 with localedef).
class CommaLocale {
 public:
  CommaLocale();
  ~CommaLocale();
  CommaLocale(const CommaLocale&) = delete;
  CommaLocale& operator=(const CommaLocale&) = delete;
  // True when printf and the global C++ locale both write 0.5 as "0,5".
  bool active() const { return active_; }
  const std::string& name() const { return name_; }

 private:
  std::string saved_c_;
  std::locale saved_cpp_;
  std::string name_;
  bool active_ = false;
};

// A count for a loop test: the integer in environment variable `name` when set (scripts/soak.sh
// sets the full counts), else `fallback` (the short count CI runs).
int env_count(const char* name, int fallback);

// Writes `text` to `path` verbatim (binary mode).
void write_file(const std::filesystem::path& path, const std::string& text);
std::string read_file(const std::filesystem::path& path);

}  // namespace anemone::test
