#include "tests/support/delay_proxy.h"

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/eventfd.h>
#include <sys/socket.h>

namespace dismantle::testing {
namespace {

using Clock = std::chrono::steady_clock;

// Bytes read from one side, due on the other at `due`.
struct Chunk {
  Clock::time_point due;
  std::string bytes;
  size_t sent = 0;
};

// One direction of a connection: read from `from`, written to `to` when due.
struct Direction {
  int from = -1;
  int to = -1;
  std::deque<Chunk> pending;
  bool closed = false;  // `from` ended: `to` is shut down once pending is written
};

struct Link {
  Direction up, down;  // client to server, server to client
  bool dead = false;
};

void NoDelay(int fd) {
  int one = 1;
  (void)::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  (void)::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
}

int ConnectTo(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  NoDelay(fd);
  return fd;
}

// Reads what `d.from` has, due `delay` from now. False when the link is to close.
bool ReadSide(Direction& d, std::chrono::microseconds delay) {
  char buffer[65536];
  for (;;) {
    const ssize_t n = ::read(d.from, buffer, sizeof buffer);
    if (n > 0) {
      d.pending.push_back(Chunk{Clock::now() + delay, std::string(buffer, static_cast<size_t>(n))});
      continue;
    }
    if (n == 0) {
      d.closed = true;
      return true;
    }
    return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
  }
}

// Writes the chunks of `d` that are due. False when the link is to close.
bool WriteSide(Direction& d, Clock::time_point now) {
  while (!d.pending.empty() && d.pending.front().due <= now) {
    Chunk& c = d.pending.front();
    const ssize_t n = ::send(d.to, c.bytes.data() + c.sent, c.bytes.size() - c.sent, MSG_NOSIGNAL);
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    c.sent += static_cast<size_t>(n);
    if (c.sent < c.bytes.size()) return true;  // the rest when it can take more
    d.pending.pop_front();
  }
  if (d.closed && d.pending.empty()) ::shutdown(d.to, SHUT_WR);
  return true;
}

}  // namespace

DelayProxy::DelayProxy(int target_port, int64_t one_way_us)
    : target_port_(target_port), one_way_us_(one_way_us) {}

DelayProxy::~DelayProxy() {
  if (thread_.joinable()) {
    const uint64_t one = 1;
    (void)::write(stop_fd_, &one, sizeof one);
    thread_.join();
  }
  if (listen_fd_ >= 0) ::close(listen_fd_);
  if (stop_fd_ >= 0) ::close(stop_fd_);
}

bool DelayProxy::Start() {
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  stop_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (listen_fd_ < 0 || stop_fd_ < 0) return false;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = 0;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t size = sizeof addr;
  if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
      ::listen(listen_fd_, 64) != 0 ||
      ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &size) != 0) {
    return false;
  }
  port_ = ntohs(addr.sin_port);
  (void)::fcntl(listen_fd_, F_SETFL, ::fcntl(listen_fd_, F_GETFL) | O_NONBLOCK);
  thread_ = std::thread([this] {
    Run();
  });
  return true;
}

void DelayProxy::Run() {
  const std::chrono::microseconds delay(one_way_us_);
  std::vector<std::unique_ptr<Link>> links;
  for (;;) {
    // Wait for bytes, a connection or the next chunk due (in nanoseconds: delays are short).
    // Sockets that can be written to are asked only when a chunk is due: otherwise the poll
    // would return at once each time.
    std::vector<pollfd> fds = {{stop_fd_, POLLIN, 0}, {listen_fd_, POLLIN, 0}};
    Clock::time_point next = Clock::time_point::max();
    const auto polled_at = Clock::now();
    for (const auto& l : links) {
      for (const Direction* d : {&l->up, &l->down}) {
        const bool due = !d->pending.empty() && d->pending.front().due <= polled_at;
        if (!d->pending.empty()) next = std::min(next, d->pending.front().due);
        fds.push_back({d->closed ? -1 : d->from, POLLIN, 0});  // poll skips a negative fd
        fds.push_back({d->to, static_cast<short>(due ? POLLOUT : 0), 0});
      }
    }
    timespec wait{};
    timespec* timeout = nullptr;
    if (next != Clock::time_point::max()) {
      const auto ns = std::max<int64_t>(
          0, std::chrono::duration_cast<std::chrono::nanoseconds>(next - Clock::now()).count());
      wait.tv_sec = static_cast<time_t>(ns / 1000000000);
      wait.tv_nsec = static_cast<long>(ns % 1000000000);
      timeout = &wait;
    }
    if (::ppoll(fds.data(), fds.size(), timeout, nullptr) < 0 && errno != EINTR) return;
    if (fds[0].revents != 0) break;
    if (fds[1].revents & POLLIN) {
      for (;;) {
        const int client = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
        if (client < 0) break;
        const int server = ConnectTo(target_port_);
        if (server < 0) {
          ::close(client);
          continue;
        }
        NoDelay(client);
        auto l = std::make_unique<Link>();
        l->up.from = client;
        l->up.to = server;
        l->down.from = server;
        l->down.to = client;
        links.push_back(std::move(l));
      }
    }
    // Only the sockets polled: `links` may have grown since.
    for (size_t i = 2; i + 1 < fds.size(); i += 2) {
      Link& l = *links[(i - 2) / 4];
      Direction& d = (((i - 2) / 2) % 2 == 0) ? l.up : l.down;
      // A peer gone: nothing more reaches it (and its socket would wake every poll).
      if ((fds[i].revents | fds[i + 1].revents) & (POLLERR | POLLNVAL)) l.dead = true;
      if (fds[i + 1].revents & POLLHUP) l.dead = true;
      if (fds[i].revents & (POLLIN | POLLHUP)) {
        if (!d.closed && !ReadSide(d, delay)) l.dead = true;
      }
    }
    const auto now = Clock::now();
    for (auto& l : links) {
      for (Direction* d : {&l->up, &l->down}) {
        if (!WriteSide(*d, now)) l->dead = true;
      }
      if (l->up.closed && l->down.closed && l->up.pending.empty() && l->down.pending.empty())
        l->dead = true;
    }
    for (auto& l : links) {
      if (l->dead) {
        ::close(l->up.from);
        ::close(l->down.from);
      }
    }
    links.erase(std::remove_if(links.begin(), links.end(),
                               [](const auto& l) {
                                 return l->dead;
                               }),
                links.end());
  }
  for (auto& l : links) {
    ::close(l->up.from);
    ::close(l->down.from);
  }
}

}  // namespace dismantle::testing
