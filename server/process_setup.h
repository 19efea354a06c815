#pragma once
// What the long-running commands (`serve`, `worker`) do first.

#include <signal.h>

#include <string>

namespace dismantle {

/// Logs to stderr at `log_level`; blocks SIGTERM and SIGINT in this thread (so in every thread
/// it starts: one thread takes them with sigwait) and ignores SIGPIPE. Returns the blocked set.
sigset_t StartProcess(const std::string& log_level);

}  // namespace dismantle
