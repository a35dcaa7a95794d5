#include "support.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <clocale>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace anemone::test {

TempDir::TempDir() {
  std::random_device rd;
  auto base = std::filesystem::temp_directory_path();
  for (int attempt = 0; attempt < 100; ++attempt) {
    auto candidate = base / ("anemone-test-" + std::to_string(::getpid()) + "-" +
                             std::to_string(rd() % 1000000));
    if (std::filesystem::create_directory(candidate)) {
      path_ = candidate;
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary directory");
}

TempDir::~TempDir() {
  if (const char* keep = std::getenv("ANEMONE_KEEP_TEST_DIRS"); keep && *keep) return;
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

CommaLocale::CommaLocale() : saved_cpp_(std::locale()) {
  const char* current = std::setlocale(LC_ALL, nullptr);
  saved_c_ = current ? current : "C";
  for (const char* candidate : {"pl_PL.UTF-8", "pl_PL.utf8", "de_DE.UTF-8", "de_DE.utf8"}) {
    if (!std::setlocale(LC_ALL, candidate)) continue;
    try {
      std::locale::global(std::locale(candidate));
    } catch (const std::runtime_error&) {
      continue;  // the C library has it but libstdc++ cannot load it: try the next one
    }
    name_ = candidate;
    break;
  }
  if (name_.empty()) return;
  // Prove the locale writes commas, both through printf and through a default iostream.
  char printed[16];
  std::snprintf(printed, sizeof printed, "%.1f", 0.5);
  std::ostringstream streamed;
  streamed << 0.5;
  active_ = std::string(printed) == "0,5" && streamed.str() == "0,5";
}

CommaLocale::~CommaLocale() {
  std::locale::global(saved_cpp_);
  std::setlocale(LC_ALL, saved_c_.c_str());
}

int env_count(const char* name, int fallback) {
  const char* env = std::getenv(name);
  if (!env || !*env) return fallback;
  return std::stoi(env);
}

std::filesystem::path data_dir() {
  if (const char* env = std::getenv("ANEMONE_DATA_DIR"); env && *env) return env;
  return ANEMONE_DATA_DIR_DEFAULT;
}

std::filesystem::path test_vectors_dir() {
  if (const char* env = std::getenv("ANEMONE_TEST_VECTORS"); env && *env) return env;
  return ANEMONE_TEST_VECTORS_DEFAULT;
}

std::filesystem::path source_dir() { return ANEMONE_SOURCE_DIR; }

std::filesystem::path anemone_binary() { return ANEMONE_BINARY; }

RunResult run_anemone(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {anemone_binary().string()};
  argv.insert(argv.end(), args.begin(), args.end());
  return run_program(argv);
}

RunResult run_program(const std::vector<std::string>& argv_in) {
  // Output goes to temporary files rather than pipes, so a chatty child never blocks.
  TempDir dir;
  auto out_path = dir / "stdout";
  auto err_path = dir / "stderr";
  pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    int out = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    int in = ::open("/dev/null", O_RDONLY);
    ::dup2(out, 1);
    ::dup2(err, 2);
    ::dup2(in, 0);
    std::vector<std::string> storage = argv_in;
    std::vector<char*> argv;
    for (auto& s : storage) argv.push_back(s.data());
    argv.push_back(nullptr);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = read_file(out_path);
  r.err = read_file(err_path);
  return r;
}

void write_file(const std::filesystem::path& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

std::string read_file(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace anemone::test
