#pragma once
// Bounds the requests whose work grows with the scene and runs on an HTTP thread (a scene's
// contact graph: 64 bodies of 64 overlapping parts took 7.8 s of CPU, went on after its client
// left, and four at once starved /healthz). At most `max_concurrent` run at once (the others are
// refused at once, to retry), each has a deadline, and each is cancelled within 50 ms of its
// client leaving.

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <list>
#include <mutex>
#include <optional>
#include <thread>

#include "core/common/cancel.h"

namespace dismantle::api {

struct HeavyWorkLimits {
  int max_concurrent = 2;      ///< heavy requests at once; 0 refuses them all
  double time_limit_s = 10.0;  ///< deadline of each
};

class HeavyWork {
 public:
  explicit HeavyWork(HeavyWorkLimits limits);
  ~HeavyWork();
  HeavyWork(const HeavyWork&) = delete;
  HeavyWork& operator=(const HeavyWork&) = delete;

  /// One admitted request: its token expires at the deadline and is cancelled when the client
  /// leaves. Releases its place when destroyed.
  class Ticket {
   public:
    Ticket(Ticket&& other) noexcept;
    Ticket& operator=(Ticket&&) = delete;
    Ticket(const Ticket&) = delete;
    ~Ticket();
    const CancelToken& token() const { return token_; }

   private:
    friend class HeavyWork;
    Ticket(HeavyWork* owner, CancelToken token, uint64_t id)
        : owner_(owner), token_(std::move(token)), id_(id) {}
    HeavyWork* owner_;
    CancelToken token_;
    uint64_t id_;
  };

  /// A ticket, or nullopt when `max_concurrent` requests hold one. `client_gone` (may be
  /// empty) is polled from a watcher thread while the ticket lives.
  std::optional<Ticket> Begin(std::function<bool()> client_gone);

  const HeavyWorkLimits& limits() const { return limits_; }
  /// Requests refused for room, and cancelled because their client left, so far.
  int64_t refused() const;
  int64_t abandoned() const;

 private:
  struct Watched {
    uint64_t id;
    CancelToken token;
    std::function<bool()> client_gone;
  };
  void End(uint64_t id);
  void Watch();

  const HeavyWorkLimits limits_;
  mutable std::mutex mu_;
  std::condition_variable wake_;
  std::list<Watched> running_;
  uint64_t next_id_ = 1;
  int64_t refused_ = 0;
  int64_t abandoned_ = 0;
  bool stopping_ = false;
  std::thread watcher_;  // started with the first ticket
};

}  // namespace dismantle::api
