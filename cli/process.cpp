#include "process.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <climits>
#include <filesystem>

#include "anemone/schema/error.hpp"

namespace anemone::cli {

std::string self_executable() { return std::filesystem::read_symlink("/proc/self/exe").string(); }

ChildProcess::ChildProcess(const std::vector<std::string>& args, const std::string& stdout_path) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw Error("cannot create a pipe");
  const pid_t parent = ::getpid();
  pid_ = ::fork();
  if (pid_ < 0) throw Error("cannot fork");
  if (pid_ == 0) {
    // The child ends with its parent: killed (even by SIGKILL), the parent would otherwise leave
    // it running, a recorder holding its mission 'recording'. SIGTERM lets it close cleanly.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(1);  // the parent died before prctl
    ::dup2(fds[1], 2);
    if (!stdout_path.empty()) {
      int out = ::open(stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (out >= 0) ::dup2(out, 1);
    }
    int in = ::open("/dev/null", O_RDONLY);
    if (in >= 0) ::dup2(in, 0);
    std::vector<std::string> storage = args;
    std::vector<char*> argv;
    argv.reserve(storage.size() + 1);
    for (auto& s : storage) argv.push_back(s.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(fds[1]);
  stderr_fd_ = fds[0];
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  if (stderr_fd_ >= 0) ::close(stderr_fd_);
}

void ChildProcess::drain(int timeout_ms) {
  pollfd p{stderr_fd_, POLLIN, 0};
  if (::poll(&p, 1, timeout_ms) <= 0) return;
  char buffer[4096];
  ssize_t n = ::read(stderr_fd_, buffer, sizeof buffer);
  if (n > 0) {
    log_.append(buffer, static_cast<std::size_t>(n));
    pending_.append(buffer, static_cast<std::size_t>(n));
  } else if (n == 0) {
    ::close(stderr_fd_);
    stderr_fd_ = -1;
  }
}

std::string ChildProcess::wait_for_line(const std::string& prefix, double timeout_s) {
  auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (true) {
    std::size_t newline;
    while ((newline = pending_.find('\n')) != std::string::npos) {
      std::string line = pending_.substr(0, newline);
      pending_.erase(0, newline + 1);
      if (line.rfind(prefix, 0) == 0) return line;
    }
    if (stderr_fd_ < 0)
      throw Error("child process ended before printing '" + prefix + "': " + log_);
    if (std::chrono::steady_clock::now() > deadline) {
      throw Error("timed out waiting for '" + prefix + "' from a child process: " + log_);
    }
    drain(100);
  }
}

int ChildProcess::stop(int signal) {
  if (pid_ <= 0) return -1;
  ::kill(pid_, signal);
  int status = 0;
  // Keep reading stderr so the child never blocks on a full pipe while it shuts down.
  while (true) {
    pid_t r = ::waitpid(pid_, &status, WNOHANG);
    if (r == pid_) break;
    if (stderr_fd_ >= 0) {
      drain(50);
    } else {
      ::usleep(20000);
    }
  }
  while (stderr_fd_ >= 0) drain(50);
  pid_ = -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace anemone::cli
