#pragma once
// One accepted TCP connection as the HTTP adapter reads and writes it, and the count of
// connections each client address holds.
//
// httplib 0.11.4 only bounds each read (5 s), so a client that sends one header line every 3 s
// held a connection thread forever, and 32 of them stopped the server. A Connection bounds the
// whole request instead: reads stop at a deadline set for the request being read (its headers,
// then its body), and the wait between keep-alive requests stops as soon as the server does.
// Plain sockets: no httplib here (http_server.cc adapts a Connection to httplib's Stream).

#include <array>
#include <chrono>
#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

#include <sys/types.h>

namespace dismantle {

class Connection {
 public:
  using Clock = std::chrono::steady_clock;

  /// Takes `fd` (a connected stream socket); the destructor shuts it down and closes it.
  /// `read_timeout` bounds one wait for bytes, `write_timeout` one wait for room to write.
  Connection(int fd, std::chrono::milliseconds read_timeout,
             std::chrono::milliseconds write_timeout);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  /// Waits for the first byte of a request: true when one is buffered or arrives within
  /// `idle`; false on timeout, when the peer closes, or once `stop()` is true (checked every
  /// 50 ms, so a stopping server does not wait out idle keep-alive connections).
  bool WaitForRequest(std::chrono::milliseconds idle, const std::function<bool()>& stop);

  /// Reads stop at `deadline` from now on (the request being read must arrive by then).
  void SetReadDeadline(Clock::time_point deadline);
  /// Reads have no deadline but the per-read timeout.
  void ClearReadDeadline();
  /// True once a read gave up because the deadline had passed.
  bool deadline_hit() const { return deadline_hit_; }

  /// Up to `size` bytes: buffered ones first, else one recv. 0 when the peer closed, -1 on a
  /// timeout, the deadline or an error.
  ssize_t Read(char* data, size_t size);
  /// True when a byte is buffered or arrives within the read timeout (and the deadline).
  bool Readable();
  /// True when the socket can take bytes within the write timeout and the peer is still there.
  bool Writable() const;
  /// One send of up to `size` bytes after Writable(); -1 when it is not.
  ssize_t Write(const char* data, size_t size);
  /// Writes all of `bytes` (each wait bounded by the write timeout); false if cut short.
  bool WriteAll(std::string_view bytes);
  /// True when the peer has closed or reset its side (buffered bytes do not count as gone).
  bool PeerGone() const;

  int fd() const { return fd_; }
  const std::string& peer_ip() const { return peer_ip_; }
  int peer_port() const { return peer_port_; }
  const std::string& local_ip() const { return local_ip_; }
  int local_port() const { return local_port_; }
  /// Whether the peer's address is a loopback one (127.0.0.0/8, ::1, ::ffff:127.x.x.x).
  bool peer_is_loopback() const { return peer_loopback_; }
  /// The answer was written while the client may still be sending (a body left unread, a
  /// refused connection): on close, end our side first and read and drop what still comes,
  /// for at most a second and 16 MiB, so that closing does not reset the connection before
  /// the client has read the answer.
  void LingerOnClose() { linger_ = true; }
  size_t bytes_written() const { return bytes_written_; }

 private:
  // Waits up to `timeout` (and the deadline) for `events`; true when they came.
  bool WaitFor(short events, std::chrono::milliseconds timeout, bool apply_deadline);

  int fd_;
  std::chrono::milliseconds read_timeout_;
  std::chrono::milliseconds write_timeout_;
  bool has_deadline_ = false;
  Clock::time_point deadline_{};
  bool deadline_hit_ = false;
  bool linger_ = false;
  std::array<char, 4096> buffer_{};
  size_t begin_ = 0;
  size_t end_ = 0;
  size_t bytes_written_ = 0;
  std::string peer_ip_;
  int peer_port_ = 0;
  std::string local_ip_;
  int local_port_ = 0;
  bool peer_loopback_ = false;
};

/// How many connections each client address holds, against a limit per client. Thread-safe.
class ClientSlots {
 public:
  /// `limit` connections per client at most; 0 means no limit.
  explicit ClientSlots(int limit) : limit_(limit) {}

  /// A held slot: released when destroyed.
  class Slot {
   public:
    Slot() = default;
    Slot(ClientSlots* owner, std::string client) : owner_(owner), client_(std::move(client)) {}
    ~Slot();
    Slot(Slot&& other) noexcept;
    Slot& operator=(Slot&& other) noexcept;
    Slot(const Slot&) = delete;
    Slot& operator=(const Slot&) = delete;
    explicit operator bool() const { return owner_ != nullptr; }

   private:
    void Release();
    ClientSlots* owner_ = nullptr;
    std::string client_;
  };

  /// A slot for `client`, or an empty one when it already holds `limit` connections.
  Slot Acquire(const std::string& client);
  /// A slot that is counted but never refused (clients the limit does not apply to).
  Slot AcquireUnlimited(const std::string& client);
  /// The connections `client` holds now.
  int Held(const std::string& client) const;
  int limit() const { return limit_; }

 private:
  const int limit_;
  mutable std::mutex mu_;
  std::map<std::string, int> held_;
};

}  // namespace dismantle
