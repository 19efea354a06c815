#include "tests/support/server_process.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <sys/prctl.h>
#include <sys/wait.h>

namespace dismantle::testing {

namespace fs = std::filesystem;

namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

pid_t Spawn(const std::vector<std::string>& argv, const std::string& out, const std::string& err) {
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  // A test that aborts takes its servers and workers with it instead of leaving them running.
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  const int o = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  ::dup2(o, STDOUT_FILENO);
  ::dup2(e, STDERR_FILENO);
  std::vector<char*> args;
  for (const std::string& a : argv)
    args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  ::execv(args[0], args.data());
  std::_Exit(127);
}

int WaitFor(pid_t pid, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    int status = 0;
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (r < 0) return -1;
    if (std::chrono::steady_clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      return -2;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace

ServerProcess::ServerProcess() {
  std::string pattern = (fs::temp_directory_path() / "dismantle_server_XXXXXX").string();
  if (::mkdtemp(pattern.data()) != nullptr) dir_ = pattern;
}

ServerProcess::~ServerProcess() {
  if (pid_ > 0) Stop(SIGKILL, 10);
  std::error_code ec;
  if (!dir_.empty()) fs::remove_all(dir_, ec);
}

bool ServerProcess::Start(const std::vector<std::string>& args, double timeout_s) {
  std::vector<std::string> argv = {DISMANTLE_BINARY, "serve",       "--port",      "0",
                                   "--db",           db_location(), "--log-level", "warn"};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string out = dir_ + "/stdout." + std::to_string(++starts_);
  pid_ = Spawn(argv, out, dir_ + "/stderr");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    // "dismantle serving on http://HOST:PORT/ ..."
    const std::string text = ReadAll(out);
    const size_t at = text.find("serving on http://");
    const size_t end = at == std::string::npos ? at : text.find('\n', at);
    if (end != std::string::npos) {
      const size_t slash = text.find('/', at + 18);
      const size_t colon = text.rfind(':', slash);
      port_ = std::atoi(text.c_str() + colon + 1);
      return port_ > 0;
    }
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      failed_start_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      pid_ = -1;
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  failed_start_status_ = -1;
  return false;
}

int ServerProcess::Stop(int signal, double timeout_s) {
  if (pid_ <= 0) return -1;
  ::kill(pid_, signal);
  const int code = WaitFor(pid_, timeout_s);
  pid_ = -1;
  port_ = 0;
  return code;
}

int ServerProcess::RunOnce(const std::vector<std::string>& args, double timeout_s,
                           std::string* err) {
  std::vector<std::string> argv = {DISMANTLE_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string err_path = dir_ + "/once.stderr";
  std::error_code ec;
  fs::remove(err_path, ec);
  const pid_t pid = Spawn(argv, dir_ + "/once.stdout", err_path);
  const int code = WaitFor(pid, timeout_s);
  if (err != nullptr) *err = ReadAll(err_path);
  return code;
}

std::string ServerProcess::log() const {
  return ReadAll(dir_ + "/stderr");
}

WorkerProcess::WorkerProcess() {
  std::string pattern = (fs::temp_directory_path() / "dismantle_worker_XXXXXX").string();
  if (::mkdtemp(pattern.data()) != nullptr) dir_ = pattern;
}

WorkerProcess::~WorkerProcess() {
  if (pid_ > 0) Stop(SIGKILL, 10);
  std::error_code ec;
  if (!dir_.empty()) fs::remove_all(dir_, ec);
}

bool WorkerProcess::Start(const std::string& url, const std::vector<std::string>& args,
                          double timeout_s) {
  std::vector<std::string> argv = {DISMANTLE_BINARY, "worker", "--db", url, "--log-level", "info"};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string out = dir_ + "/stdout." + std::to_string(++starts_);
  pid_ = Spawn(argv, out, dir_ + "/stderr");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (ReadAll(out).find(" running ") != std::string::npos) return true;
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

int WorkerProcess::Stop(int signal, double timeout_s) {
  if (pid_ <= 0) return -1;
  ::kill(pid_, signal);
  const int code = WaitFor(pid_, timeout_s);
  pid_ = -1;
  return code;
}

std::string WorkerProcess::log() const {
  return ReadAll(dir_ + "/stderr");
}

}  // namespace dismantle::testing
