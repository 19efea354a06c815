// The benchmarks' delay proxy (tests/support/delay_proxy.h): bytes arrive whole, in order and
// late by the delay, each way.

#include "tests/support/delay_proxy.h"

#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

namespace dismantle::testing {
namespace {

int Listen(int* port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t size = sizeof addr;
  EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  EXPECT_EQ(::listen(fd, 4), 0);
  EXPECT_EQ(::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &size), 0);
  *port = ntohs(addr.sin_port);
  return fd;
}

int Connect(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  return fd;
}

bool ReadAll(int fd, std::string* out, size_t n) {
  char buffer[65536];
  while (out->size() < n) {
    const ssize_t got = ::read(fd, buffer, std::min(sizeof buffer, n - out->size()));
    if (got <= 0) return false;
    out->append(buffer, static_cast<size_t>(got));
  }
  return true;
}

bool WriteAll(int fd, const std::string& bytes) {
  size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + sent, bytes.size() - sent);
    if (n <= 0) return false;
    sent += static_cast<size_t>(n);
  }
  return true;
}

// An echo server behind a proxy of 25 ms each way: a round trip takes at least 50 ms, and a
// megabyte comes back whole and in order.
TEST(DelayProxyTest, EchoesLateWholeAndInOrder) {
  int target = 0;
  const int listener = Listen(&target);
  std::thread echo([&] {
    const int conn = ::accept(listener, nullptr, nullptr);
    char buffer[65536];
    for (;;) {
      const ssize_t n = ::read(conn, buffer, sizeof buffer);
      if (n <= 0 || !WriteAll(conn, std::string(buffer, static_cast<size_t>(n)))) break;
    }
    ::close(conn);
  });
  {
    DelayProxy proxy(target, 25000);
    ASSERT_TRUE(proxy.Start());
    const int client = Connect(proxy.port());
    const auto start = std::chrono::steady_clock::now();
    ASSERT_TRUE(WriteAll(client, "ping"));
    std::string back;
    ASSERT_TRUE(ReadAll(client, &back, 4));
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    EXPECT_EQ(back, "ping");
    EXPECT_GE(ms, 50.0);
    EXPECT_LT(ms, 1000.0);
    std::string big(1 << 20, '\0');
    for (size_t i = 0; i < big.size(); ++i)
      big[i] = static_cast<char>(i * 7919 % 251);
    std::thread writer([&] {
      EXPECT_TRUE(WriteAll(client, big));
    });
    std::string echoed;
    EXPECT_TRUE(ReadAll(client, &echoed, big.size()));
    writer.join();
    EXPECT_TRUE(echoed == big);
    ::close(client);
  }
  echo.join();
  ::close(listener);
}

}  // namespace
}  // namespace dismantle::testing
