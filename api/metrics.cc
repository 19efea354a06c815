#include "api/metrics.h"

#include <cstdio>

namespace dismantle::api {

void Metrics::ObserveRequest(const std::string& method, const std::string& route, int status,
                             double seconds) {
  std::lock_guard<std::mutex> lock(mu_);
  ++requests_[{method + " " + route, status}];
  size_t b = 0;
  while (b < kBuckets.size() && seconds > kBuckets[b])
    ++b;
  ++latency_[b];
  latency_sum_ += seconds;
  ++latency_count_;
}

void Metrics::JobFinished(const std::string& state) {
  std::lock_guard<std::mutex> lock(mu_);
  ++jobs_finished_[state];
}

std::string Metrics::Render(const std::string& gauges) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::string out;
  char line[512];
  out += "# HELP dismantle_http_requests_total HTTP requests by route and status.\n";
  out += "# TYPE dismantle_http_requests_total counter\n";
  for (const auto& [key, count] : requests_) {
    const std::string& route = key.first;
    const size_t space = route.find(' ');
    std::snprintf(line, sizeof(line),
                  "dismantle_http_requests_total{method=\"%s\",route=\"%s\",status=\"%d\"} %lld\n",
                  route.substr(0, space).c_str(), route.substr(space + 1).c_str(), key.second,
                  static_cast<long long>(count));
    out += line;
  }
  out += "# HELP dismantle_http_request_duration_seconds Time to answer a request.\n";
  out += "# TYPE dismantle_http_request_duration_seconds histogram\n";
  int64_t cumulative = 0;
  for (size_t b = 0; b < kBuckets.size(); ++b) {
    cumulative += latency_[b];
    std::snprintf(line, sizeof(line),
                  "dismantle_http_request_duration_seconds_bucket{le=\"%g\"} %lld\n", kBuckets[b],
                  static_cast<long long>(cumulative));
    out += line;
  }
  cumulative += latency_[kBuckets.size()];
  std::snprintf(line, sizeof(line),
                "dismantle_http_request_duration_seconds_bucket{le=\"+Inf\"} %lld\n"
                "dismantle_http_request_duration_seconds_sum %.6f\n"
                "dismantle_http_request_duration_seconds_count %lld\n",
                static_cast<long long>(cumulative), latency_sum_,
                static_cast<long long>(latency_count_));
  out += line;
  out += "# HELP dismantle_jobs_finished_total Jobs that reached a final state.\n";
  out += "# TYPE dismantle_jobs_finished_total counter\n";
  for (const auto& [state, count] : jobs_finished_) {
    std::snprintf(line, sizeof(line), "dismantle_jobs_finished_total{state=\"%s\"} %lld\n",
                  state.c_str(), static_cast<long long>(count));
    out += line;
  }
  out += "# HELP dismantle_simulations_total Stability simulations started.\n";
  out += "# TYPE dismantle_simulations_total counter\n";
  std::snprintf(line, sizeof(line), "dismantle_simulations_total %lld\n",
                static_cast<long long>(simulations_.load()));
  out += line;
  out += gauges;
  return out;
}

}  // namespace dismantle::api
