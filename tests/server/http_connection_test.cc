// The connection layer under httplib: a request's deadline, the wait between keep-alive
// requests, a peer that leaves, and the connections per client.

#include "server/http_connection.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>
#include <sys/socket.h>

#include "server/log_text.h"

namespace dismantle {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// A connected pair: the server side as a Connection, the client side as a bare socket.
struct Pair {
  Pair() {
    int fds[2];
    EXPECT_EQ(socketpair(AF_UNIX, SOCK_STREAM, 0, fds), 0);
    server = std::make_unique<Connection>(fds[0], 5000ms, 1000ms);
    client = fds[1];
  }
  ~Pair() {
    if (client >= 0) close(client);
  }
  void Send(const std::string& s) {
    ASSERT_EQ(write(client, s.data(), s.size()), ssize_t(s.size()));
  }
  std::unique_ptr<Connection> server;
  int client = -1;
};

TEST(ConnectionTest, ReadsBufferedBytesThenStopsAtTheDeadline) {
  Pair p;
  p.Send("GET / HTTP/1.1\r\n");
  p.server->SetReadDeadline(Clock::now() + 300ms);
  char buf[64];
  EXPECT_EQ(p.server->Read(buf, 3), 3);
  EXPECT_EQ(std::string(buf, 3), "GET");
  EXPECT_EQ(p.server->Read(buf, sizeof(buf)), 13);  // the rest of what was buffered
  const auto start = Clock::now();
  EXPECT_EQ(p.server->Read(buf, sizeof(buf)), -1);  // nothing more: the deadline, not 5 s
  const double waited = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_TRUE(p.server->deadline_hit());
  EXPECT_GT(waited, 0.2);
  EXPECT_LT(waited, 1.0);
}

TEST(ConnectionTest, ADripDoesNotExtendTheDeadline) {
  Pair p;
  std::atomic<bool> stop{false};
  std::thread drip([&] {
    while (!stop) {
      (void)!write(p.client, "x", 1);
      std::this_thread::sleep_for(50ms);
    }
  });
  p.server->SetReadDeadline(Clock::now() + 400ms);
  char c;
  int got = 0;
  const auto start = Clock::now();
  while (p.server->Read(&c, 1) == 1)
    ++got;
  stop = true;
  drip.join();
  EXPECT_TRUE(p.server->deadline_hit());
  EXPECT_GT(got, 2);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 1.0);
}

TEST(ConnectionTest, WaitForRequestEndsOnStopAndOnClose) {
  Pair p;
  std::atomic<bool> stopping{false};
  std::thread stopper([&] {
    std::this_thread::sleep_for(100ms);
    stopping = true;
  });
  auto start = Clock::now();
  EXPECT_FALSE(p.server->WaitForRequest(10s, [&] {
    return stopping.load();
  }));
  stopper.join();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 0.5);
  p.Send("G");
  EXPECT_TRUE(p.server->WaitForRequest(1s, {}));
  char c;
  EXPECT_EQ(p.server->Read(&c, 1), 1);
  EXPECT_FALSE(p.server->PeerGone());
  close(p.client);
  p.client = -1;
  EXPECT_TRUE(p.server->PeerGone());
  start = Clock::now();
  EXPECT_FALSE(p.server->WaitForRequest(10s, {}));
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 0.5);
}

TEST(ConnectionTest, AHalfClosedPeerWithARequestIsNotGone) {
  Pair p;
  p.Send("GET / HTTP/1.1\r\n\r\n");
  shutdown(p.client, SHUT_WR);
  EXPECT_FALSE(p.server->PeerGone()) << "its request is still to be read";
  char buf[64];
  EXPECT_GT(p.server->Read(buf, sizeof(buf)), 0);
  EXPECT_TRUE(p.server->PeerGone());
}

TEST(ClientSlotsTest, ALimitPerClientAndSlotsReleasedOnDestruction) {
  ClientSlots slots(2);
  auto a1 = slots.Acquire("10.0.0.1");
  auto a2 = slots.Acquire("10.0.0.1");
  EXPECT_TRUE(a1);
  EXPECT_TRUE(a2);
  EXPECT_FALSE(slots.Acquire("10.0.0.1"));
  EXPECT_TRUE(slots.Acquire("10.0.0.2"));
  EXPECT_EQ(slots.Held("10.0.0.1"), 2);
  {
    ClientSlots::Slot moved = std::move(a1);
    EXPECT_EQ(slots.Held("10.0.0.1"), 2);
  }
  EXPECT_EQ(slots.Held("10.0.0.1"), 1);
  EXPECT_TRUE(slots.Acquire("10.0.0.1"));
  auto unlimited = slots.AcquireUnlimited("10.0.0.1");
  EXPECT_EQ(slots.Held("10.0.0.1"), 2);
  EXPECT_EQ(ClientSlots(0).Acquire("x") ? 1 : 0, 1) << "0 is no limit";
}

TEST(LogTextTest, ControlBytesAreEscaped) {
  EXPECT_EQ(Printable("/v1/a\nINFO forged"), "/v1/a\\x0aINFO forged");
  EXPECT_EQ(Printable("\x1b[31mred"), "\\x1b[31mred");
  EXPECT_EQ(Printable("a\\b"), "a\\x5cb");
  EXPECT_EQ(Printable(std::string(400, 'x')).size(), 303u);
}

}  // namespace
}  // namespace dismantle
