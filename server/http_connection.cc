#include "server/http_connection.h"

#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

namespace dismantle {

namespace {

// The address of `addr` as text, and whether it is a loopback one.
void Describe(const sockaddr_storage& addr, std::string* ip, int* port, bool* loopback) {
  char text[INET6_ADDRSTRLEN] = {};
  if (addr.ss_family == AF_INET) {
    const auto* in = reinterpret_cast<const sockaddr_in*>(&addr);
    inet_ntop(AF_INET, &in->sin_addr, text, sizeof(text));
    *port = ntohs(in->sin_port);
    if (loopback) *loopback = (ntohl(in->sin_addr.s_addr) >> 24) == 127;
  } else if (addr.ss_family == AF_INET6) {
    const auto* in6 = reinterpret_cast<const sockaddr_in6*>(&addr);
    inet_ntop(AF_INET6, &in6->sin6_addr, text, sizeof(text));
    *port = ntohs(in6->sin6_port);
    if (loopback) {
      const uint8_t* b = in6->sin6_addr.s6_addr;
      const bool mapped = IN6_IS_ADDR_V4MAPPED(&in6->sin6_addr);
      *loopback = IN6_IS_ADDR_LOOPBACK(&in6->sin6_addr) || (mapped && b[12] == 127);
    }
  } else {
    *port = 0;
    if (loopback) *loopback = addr.ss_family == AF_UNIX;
  }
  *ip = text;
}

}  // namespace

Connection::Connection(int fd, std::chrono::milliseconds read_timeout,
                       std::chrono::milliseconds write_timeout)
    : fd_(fd), read_timeout_(read_timeout), write_timeout_(write_timeout) {
  sockaddr_storage addr{};
  socklen_t len = sizeof(addr);
  if (getpeername(fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
    Describe(addr, &peer_ip_, &peer_port_, &peer_loopback_);
  }
  addr = {};
  len = sizeof(addr);
  if (getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
    Describe(addr, &local_ip_, &local_port_, nullptr);
  }
}

Connection::~Connection() {
  if (fd_ < 0) return;
  // Closing with unread bytes sends a reset, which can destroy the answer just written (a 503
  // or 408) before the client reads it: drop what has arrived, then close.
  char sink[4096];
  if (linger_) {
    // Our FIN goes after the answer; the client reads both, and stops sending or closes.
    shutdown(fd_, SHUT_WR);
    const Clock::time_point until = Clock::now() + std::chrono::seconds(1);
    size_t dropped = 0;
    while (dropped < (size_t{16} << 20)) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count();
      if (left <= 0) break;
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(left)) <= 0) break;
      const ssize_t n = recv(fd_, sink, sizeof(sink), 0);
      if (n <= 0) break;
      dropped += static_cast<size_t>(n);
    }
  } else {
    for (int i = 0; i < 16 && recv(fd_, sink, sizeof(sink), MSG_DONTWAIT) > 0; ++i) {
    }
  }
  shutdown(fd_, SHUT_RDWR);
  close(fd_);
}

bool Connection::WaitFor(short events, std::chrono::milliseconds timeout, bool apply_deadline) {
  Clock::time_point until = Clock::now() + timeout;
  if (apply_deadline && has_deadline_ && deadline_ < until) until = deadline_;
  for (Clock::time_point now = Clock::now(); now < until; now = Clock::now()) {
    // Rounded up: poll's milliseconds must not end the wait before `until`.
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(until - now).count();
    pollfd p{fd_, events, 0};
    const int n = poll(&p, 1, static_cast<int>(left));
    if (n > 0) return true;
    if (n < 0 && errno != EINTR) return false;
  }
  if (apply_deadline && has_deadline_ && Clock::now() >= deadline_) deadline_hit_ = true;
  return false;
}

bool Connection::WaitForRequest(std::chrono::milliseconds idle, const std::function<bool()>& stop) {
  if (begin_ < end_) return true;
  const Clock::time_point until = Clock::now() + idle;
  while (Clock::now() < until) {
    if (stop && stop()) return false;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now());
    if (WaitFor(POLLIN, std::min(left, std::chrono::milliseconds(50)), false)) {
      // Readable: a request, or the peer closing (the read that follows sees the end).
      return !PeerGone();
    }
  }
  return false;
}

void Connection::SetReadDeadline(Clock::time_point deadline) {
  has_deadline_ = true;
  deadline_ = deadline;
  deadline_hit_ = false;
}

void Connection::ClearReadDeadline() {
  has_deadline_ = false;
  deadline_hit_ = false;
}

ssize_t Connection::Read(char* data, size_t size) {
  if (begin_ == end_) {
    if (has_deadline_ && Clock::now() >= deadline_) {
      deadline_hit_ = true;
      return -1;
    }
    if (!WaitFor(POLLIN, read_timeout_, true)) return -1;
    ssize_t n;
    do {
      n = recv(fd_, buffer_.data(), buffer_.size(), 0);
    } while (n < 0 && errno == EINTR);
    if (n <= 0) return n;
    begin_ = 0;
    end_ = static_cast<size_t>(n);
  }
  const size_t n = std::min(size, end_ - begin_);
  std::memcpy(data, buffer_.data() + begin_, n);
  begin_ += n;
  return static_cast<ssize_t>(n);
}

bool Connection::Readable() {
  return begin_ < end_ || WaitFor(POLLIN, read_timeout_, true);
}

bool Connection::Writable() const {
  pollfd p{fd_, POLLOUT, 0};
  int n;
  do {
    n = poll(&p, 1, static_cast<int>(write_timeout_.count()));
  } while (n < 0 && errno == EINTR);
  if (n <= 0 || (p.revents & (POLLERR | POLLHUP)) != 0) return false;
  return !PeerGone();
}

ssize_t Connection::Write(const char* data, size_t size) {
  if (!Writable()) return -1;
  ssize_t n;
  do {
    n = send(fd_, data, size, MSG_NOSIGNAL);
  } while (n < 0 && errno == EINTR);
  if (n > 0) bytes_written_ += static_cast<size_t>(n);
  return n;
}

bool Connection::WriteAll(std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = Write(bytes.data(), bytes.size());
    if (n <= 0) return false;
    bytes.remove_prefix(static_cast<size_t>(n));
  }
  return true;
}

bool Connection::PeerGone() const {
  pollfd p{fd_, static_cast<short>(POLLIN | POLLRDHUP), 0};
  if (poll(&p, 1, 0) <= 0) return false;  // nothing happened: still there
  if ((p.revents & (POLLERR | POLLHUP)) != 0) return true;
  // Readable or half-closed: a half-closed peer may still have sent a request we have not
  // read, so it is gone only when nothing is left to read.
  char byte;
  ssize_t n;
  do {
    n = recv(fd_, &byte, 1, MSG_PEEK | MSG_DONTWAIT);
  } while (n < 0 && errno == EINTR);
  if (n > 0) return false;
  if (n == 0) return true;
  return errno != EAGAIN && errno != EWOULDBLOCK;
}

ClientSlots::Slot::~Slot() {
  Release();
}

ClientSlots::Slot::Slot(Slot&& other) noexcept
    : owner_(other.owner_), client_(std::move(other.client_)) {
  other.owner_ = nullptr;
}

ClientSlots::Slot& ClientSlots::Slot::operator=(Slot&& other) noexcept {
  if (this != &other) {
    Release();
    owner_ = other.owner_;
    client_ = std::move(other.client_);
    other.owner_ = nullptr;
  }
  return *this;
}

void ClientSlots::Slot::Release() {
  if (owner_ == nullptr) return;
  std::lock_guard<std::mutex> lock(owner_->mu_);
  auto it = owner_->held_.find(client_);
  if (it != owner_->held_.end() && --it->second <= 0) owner_->held_.erase(it);
  owner_ = nullptr;
}

ClientSlots::Slot ClientSlots::Acquire(const std::string& client) {
  std::lock_guard<std::mutex> lock(mu_);
  int& held = held_[client];
  if (limit_ > 0 && held >= limit_) {
    if (held == 0) held_.erase(client);
    return Slot();
  }
  ++held;
  return Slot(this, client);
}

ClientSlots::Slot ClientSlots::AcquireUnlimited(const std::string& client) {
  std::lock_guard<std::mutex> lock(mu_);
  ++held_[client];
  return Slot(this, client);
}

int ClientSlots::Held(const std::string& client) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = held_.find(client);
  return it == held_.end() ? 0 : it->second;
}

}  // namespace dismantle
