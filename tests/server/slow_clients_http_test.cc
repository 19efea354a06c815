// End-to-end: slow clients cannot take the server. Before, 32 connections sending one header
// line every 3 s held all 32 connection threads (httplib bounds each read, not the request)
// and every other client waited; an idle keep-alive connection held SIGTERM for about 5 s.
// Now a request's headers must arrive within --header-timeout (408), a client address holds
// at most --max-client-connections threads (503 beyond), and a stop does not wait for idle
// connections.

#include <poll.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include "tests/support/http_client.h"
#include "tests/support/http_testing.h"
#include "tests/support/server_process.h"

namespace dismantle {
namespace {

using testing::HttpClient;
using testing::HttpReply;
using testing::SecondsSince;
using testing::ServerProcess;
using Clock = std::chrono::steady_clock;

// A TCP connection to the server from `source` (any 127.x.y.z address is this machine's
// loopback), so that one test can be several clients.
class RawConnection {
 public:
  RawConnection(int port, const char* source) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in from{};
    from.sin_family = AF_INET;
    inet_pton(AF_INET, source, &from.sin_addr);
    bind(fd_, reinterpret_cast<sockaddr*>(&from), sizeof(from));
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
    connected_ = connect(fd_, reinterpret_cast<sockaddr*>(&to), sizeof(to)) == 0;
  }
  ~RawConnection() {
    if (fd_ >= 0) close(fd_);
  }
  RawConnection(const RawConnection&) = delete;
  RawConnection& operator=(const RawConnection&) = delete;

  bool connected() const { return connected_; }
  bool Send(const std::string& bytes) {
    return send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) ==
           static_cast<ssize_t>(bytes.size());
  }
  // Everything the server sends within `timeout_s`, up to its close.
  std::string ReadAll(double timeout_s, bool* closed) {
    std::string out;
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
    *closed = false;
    while (Clock::now() < deadline) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      char buf[4096];
      const ssize_t n = recv(fd_, buf, sizeof(buf), 0);
      if (n <= 0) {
        *closed = true;
        break;
      }
      out.append(buf, static_cast<size_t>(n));
    }
    return out;
  }
  // True when the server has answered something or closed, without waiting.
  bool Answered() {
    pollfd p{fd_, POLLIN, 0};
    return poll(&p, 1, 0) > 0;
  }

 private:
  int fd_ = -1;
  bool connected_ = false;
};

int StatusOf(const std::string& reply) {
  if (reply.rfind("HTTP/1.1 ", 0) != 0 || reply.size() < 12) return 0;
  return std::stoi(reply.substr(9, 3));
}

TEST(SlowClientsTest, HeadersDrippedPastTheDeadlineGet408AndTheConnectionCloses) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--header-timeout", "2"})) << server.log();
  RawConnection c(server.port(), "127.0.0.1");
  ASSERT_TRUE(c.connected());
  const auto start = Clock::now();
  ASSERT_TRUE(c.Send("GET /healthz HTTP/1.1\r\n"));
  // One header line a second: each read is well within the read timeout, the whole is not.
  bool closed = false;
  std::string reply;
  for (int i = 0; i < 8 && !c.Answered(); ++i) {
    c.Send("X-Drip-" + std::to_string(i) + ": 1\r\n");
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  reply = c.ReadAll(3.0, &closed);
  const double seconds = SecondsSince(start);
  EXPECT_EQ(StatusOf(reply), 408) << reply;
  EXPECT_NE(reply.find("urn:dismantle:problem:request-timeout"), std::string::npos) << reply;
  EXPECT_TRUE(closed);
  EXPECT_GT(seconds, 1.5);
  EXPECT_LT(seconds, 5.0);
  // The same request sent at once is answered on a new connection.
  HttpClient http(server.port(), 5.0);
  EXPECT_EQ(http.Get("/healthz").status, 200);
  // The refusal is counted.
  EXPECT_NE(http.Get("/metrics").body.find("route=\"refused\",status=\"408\""), std::string::npos);
}

TEST(SlowClientsTest, ABodySentTooSlowlyGets408) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--header-timeout", "2"})) << server.log();
  RawConnection c(server.port(), "127.0.0.1");
  ASSERT_TRUE(c.connected());
  const auto start = Clock::now();
  ASSERT_TRUE(
      c.Send("POST /v1/scenes HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
             "Content-Length: 1000\r\n\r\n{"));
  for (int i = 0; i < 8 && !c.Answered(); ++i) {
    c.Send(" ");
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  bool closed = false;
  const std::string reply = c.ReadAll(3.0, &closed);
  EXPECT_EQ(StatusOf(reply), 408) << reply;
  EXPECT_TRUE(closed);
  EXPECT_LT(SecondsSince(start), 6.0);
}

// 32 slow clients from one address (the attack) while another client asks for
// /healthz: it is answered at once, every time.
TEST(SlowClientsTest, ThirtyTwoSlowClientsDoNotBlockAnotherClient) {
  ServerProcess server;
  ASSERT_TRUE(server.Start(
      {"--header-timeout", "4", "--max-client-connections", "4", "--limit-loopback-clients"}))
      << server.log();
  const int port = server.port();
  std::vector<std::unique_ptr<RawConnection>> slow;
  for (int i = 0; i < 32; ++i) {
    slow.push_back(std::make_unique<RawConnection>(port, "127.0.0.2"));
    ASSERT_TRUE(slow.back()->connected());
    slow.back()->Send("GET /healthz HTTP/1.1\r\n");
  }
  std::atomic<bool> done{false};
  std::thread drip([&] {
    for (int round = 0; !done; ++round) {
      for (auto& c : slow)
        if (!c->Answered()) c->Send("X-Drip-" + std::to_string(round) + ": 1\r\n");
      for (int k = 0; k < 10 && !done; ++k)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  double worst = 0.0;
  int answered = 0;
  for (int i = 0; i < 12; ++i) {
    HttpClient http(port, 5.0);
    const auto start = Clock::now();
    const HttpReply r = http.Get("/healthz");
    worst = std::max(worst, SecondsSince(start));
    if (r.status == 200) ++answered;
    std::this_thread::sleep_for(std::chrono::milliseconds(400));
  }
  done = true;
  drip.join();
  EXPECT_EQ(answered, 12);
  EXPECT_LT(worst, 1.0) << "slowest /healthz under the attack";
  // The slow ones were refused beyond the limit (503) or timed out (408), never served.
  int refused = 0, timed_out = 0;
  for (auto& c : slow) {
    bool closed = false;
    const int status = StatusOf(c->ReadAll(6.0, &closed));
    if (status == 503) ++refused;
    if (status == 408) ++timed_out;
  }
  EXPECT_EQ(refused + timed_out, 32);
  EXPECT_GE(refused, 1);
  EXPECT_GE(timed_out, 1);
}

TEST(SlowClientsTest, StopDoesNotWaitForAnIdleKeepAliveConnection) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port(), 5.0);
  ASSERT_EQ(http.Get("/healthz").status, 200);  // the connection stays open, idle
  const auto start = Clock::now();
  EXPECT_EQ(server.Stop(SIGTERM), 0);
  EXPECT_LT(SecondsSince(start), 2.0) << "was about 5 s: the keep-alive wait";
}

}  // namespace
}  // namespace dismantle
