#pragma once
// Counters and a latency histogram in Prometheus text format, for GET /metrics.

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>

namespace dismantle::api {

class Metrics {
 public:
  /// Counts one request of `route` (its path template) answered with `status` in `seconds`.
  void ObserveRequest(const std::string& method, const std::string& route, int status,
                      double seconds);
  /// Counts one stability simulation started by a worker.
  void AddSimulations(int64_t n) { simulations_ += n; }
  /// Counts a job reaching a final state ("succeeded", ...).
  void JobFinished(const std::string& state);

  /// The exposition text; `gauges` are extra lines (already formatted) such as the queue length.
  std::string Render(const std::string& gauges) const;

 private:
  static constexpr std::array<double, 12> kBuckets = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                                      0.05,   0.1,   0.25,   0.5,   1.0,  2.5};
  mutable std::mutex mu_;
  std::map<std::pair<std::string, int>, int64_t> requests_;  // (method route, status)
  std::array<int64_t, kBuckets.size() + 1> latency_{};       // last: +Inf
  double latency_sum_ = 0.0;
  int64_t latency_count_ = 0;
  std::map<std::string, int64_t> jobs_finished_;
  std::atomic<int64_t> simulations_{0};
};

}  // namespace dismantle::api
