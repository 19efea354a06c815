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

  /// Makes the server use `location` (a postgresql:// URL) instead of <dir>/dismantle.db.
  void UseDatabase(const std::string& location) { db_location_ = location; }
  /// The --db the server is started with.
  std::string db_location() const { return db_location_.empty() ? db_path() : db_location_; }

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
  std::string db_location_;
  pid_t pid_ = -1;
  int port_ = 0;
  int starts_ = 0;
  int failed_start_status_ = 0;
};

/// The real `dismantle worker` as a child process on a shared database.
class WorkerProcess {
 public:
  WorkerProcess();
  ~WorkerProcess();  ///< kills it (if running) and removes its folder
  WorkerProcess(const WorkerProcess&) = delete;
  WorkerProcess& operator=(const WorkerProcess&) = delete;

  /// Starts `dismantle worker --db <url>` plus `args` and waits for its "running" line.
  bool Start(const std::string& url, const std::vector<std::string>& args = {},
             double timeout_s = 20.0);
  /// Sends `signal` and waits for the exit; returns the exit status (128 + signal if killed).
  int Stop(int signal = 15, double timeout_s = 30.0);
  pid_t pid() const { return pid_; }
  std::string log() const;

 private:
  std::string dir_;
  pid_t pid_ = -1;
  int starts_ = 0;
};

}  // namespace dismantle::testing
