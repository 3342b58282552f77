// A child process a cross-process test starts and stops by its PID (never by name); it
// gets SIGKILL when the test process dies (PR_SET_PDEATHSIG), so nothing is left behind.
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

namespace swimcap::testing {

class ChildProcess {
 public:
  ChildProcess() = default;
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ~ChildProcess() { Kill(); }

  /// Starts argv[0] (an absolute path) with stdout+stderr appended to `log_path`.
  /// Returns false and sets error() on failure.
  bool Start(const std::vector<std::string>& argv, const std::string& log_path);
  /// SIGKILL and reap; no-op when not running.
  void Kill();
  /// True while the child has not exited (reaps it if it has).
  bool Running();
  pid_t pid() const { return pid_; }
  const std::string& error() const { return error_; }

 private:
  pid_t pid_ = -1;
  std::string error_;
};

}  // namespace swimcap::testing
