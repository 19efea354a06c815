#pragma once
// A TCP proxy on 127.0.0.1 that holds every byte for a fixed time in each direction: the
// round trip of another machine on this one (no netem here), for benchmarks. One thread
// forwards every connection; what it reads is written on once its time has come, in order.

#include <atomic>
#include <cstdint>
#include <thread>

namespace dismantle::testing {

class DelayProxy {
 public:
  /// Forwards to 127.0.0.1:`target_port`, each direction `one_way_us` late.
  DelayProxy(int target_port, int64_t one_way_us);
  ~DelayProxy();
  DelayProxy(const DelayProxy&) = delete;
  DelayProxy& operator=(const DelayProxy&) = delete;

  /// Listens on a free port and starts forwarding; false if it cannot listen.
  bool Start();
  int port() const { return port_; }

 private:
  void Run();

  const int target_port_;
  const int64_t one_way_us_;
  int listen_fd_ = -1;
  int stop_fd_ = -1;  // an eventfd: Run leaves its poll when it is written
  int port_ = 0;
  std::thread thread_;
};

}  // namespace dismantle::testing
