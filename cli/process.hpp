#pragma once
// A child process of this binary, for commands that orchestrate others (demo): started with
// fork/exec, its stderr read line by line through a pipe, stopped with a signal.

#include <sys/types.h>
#include <string>
#include <vector>

namespace anemone::cli {

class ChildProcess {
 public:
  // Starts `args` (args[0] is the program path; no shell). stdout goes to `stdout_path` (or is
  // inherited when empty); stderr is piped to this process. The child gets SIGTERM when this
  // process dies, however it dies (PR_SET_PDEATHSIG): no orphan outlives a killed parent.
  explicit ChildProcess(const std::vector<std::string>& args, const std::string& stdout_path = "");
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ~ChildProcess();  // kills (SIGKILL) and reaps a child still running

  // Reads stderr until a line starting with `prefix` arrives and returns that line; throws
  // Error when the child exits or `timeout_s` passes first. Other lines are kept in log().
  std::string wait_for_line(const std::string& prefix, double timeout_s);
  // Sends `signal` and waits for the exit; returns the exit code (128 + signal when killed).
  int stop(int signal);
  // Everything read from stderr so far (plus the rest after stop()).
  const std::string& log() const { return log_; }
  pid_t pid() const { return pid_; }

 private:
  void drain(int timeout_ms);
  pid_t pid_ = -1;
  int stderr_fd_ = -1;
  std::string log_;
  std::string pending_;
};

// Path of the running executable (/proc/self/exe).
std::string self_executable();

}  // namespace anemone::cli
