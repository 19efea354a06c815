#pragma once
// The real `dismantle serve` as a child process on port 0 with a database in a temporary
// folder, for end-to-end tests and benchmarks.

#include <string>
#include <vector>

#include <sys/types.h>

namespace dismantle::testing {

class ServerProcess {
 public:
  /// A new temporary folder; the server is not started yet.
  ServerProcess();
  /// Kills the server (if running) and removes the folder.
  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  /// Starts `dismantle serve --port 0 --db <dir>/dismantle.db` plus `args` and waits for the
  /// line that names the port. Returns false (with the server's stderr in `log()`) if it exits
  /// or does not print the port within `timeout_s`.
  bool Start(const std::vector<std::string>& args = {}, double timeout_s = 20.0);
  /// Sends `signal` and waits for the exit; returns the exit status (128 + signal if killed).
  int Stop(int signal = 15, double timeout_s = 30.0);
  /// Runs the binary with `args` (same database) to completion and returns its exit code.
  int RunOnce(const std::vector<std::string>& args, double timeout_s, std::string* err);

  /// How the last failed Start ended: the exit status (128 + signal if killed), or -1 when the
  /// server was still running without having printed its port.
  int failed_start_status() const { return failed_start_status_; }
  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  const std::string& dir() const { return dir_; }
  std::string db_path() const { return dir_ + "/dismantle.db"; }
  /// The server's stderr so far.
  std::string log() const;

 private:
  std::string dir_;
  pid_t pid_ = -1;
  int port_ = 0;
  int starts_ = 0;
  int failed_start_status_ = 0;
};

}  // namespace dismantle::testing
