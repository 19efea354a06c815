#include "tests/support/http_client.h"

#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

namespace dismantle::testing {

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  return s;
}

}  // namespace

std::string HttpReply::Header(const std::string& name) const {
  auto it = headers.find(Lower(name));
  return it == headers.end() ? std::string() : it->second;
}

HttpClient::HttpClient(int port, double timeout_s) : port_(port), timeout_s_(timeout_s) {}

HttpClient::~HttpClient() {
  Close();
}

bool HttpClient::Connect() {
  Close();
  fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd_ < 0) return false;
  int one = 1;
  setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port_));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    Close();
    return false;
  }
  buffer_.clear();
  return true;
}

void HttpClient::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  buffer_.clear();
}

bool HttpClient::SendAll(const std::string& bytes) {
  size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return false;
    sent += static_cast<size_t>(n);
  }
  return true;
}

bool HttpClient::Fill() {
  pollfd p{fd_, POLLIN, 0};
  const int ready = ::poll(&p, 1, static_cast<int>(timeout_s_ * 1000));
  if (ready <= 0) return false;
  char chunk[65536];
  const ssize_t n = ::recv(fd_, chunk, sizeof(chunk), 0);
  if (n <= 0) return false;
  buffer_.append(chunk, static_cast<size_t>(n));
  return true;
}

HttpReply HttpClient::ReadReply(bool head) {
  HttpReply reply;
  size_t end;
  while ((end = buffer_.find("\r\n\r\n")) == std::string::npos) {
    if (!Fill()) return reply;
  }
  const std::string head_text = buffer_.substr(0, end);
  buffer_.erase(0, end + 4);
  size_t line_end = head_text.find("\r\n");
  const std::string status_line = head_text.substr(0, line_end);
  const size_t sp = status_line.find(' ');
  if (sp == std::string::npos) return reply;
  reply.status = std::atoi(status_line.c_str() + sp + 1);
  while (line_end != std::string::npos) {
    const size_t start = line_end + 2;
    line_end = head_text.find("\r\n", start);
    const std::string line = head_text.substr(start, line_end - start);
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string value = line.substr(colon + 1);
    value.erase(0, value.find_first_not_of(' '));
    reply.headers.emplace(Lower(line.substr(0, colon)), value);
  }
  if (head || reply.status == 204 || reply.status == 304) return reply;
  const std::string length = reply.Header("content-length");
  if (!length.empty()) {
    const size_t n = std::strtoull(length.c_str(), nullptr, 10);
    while (buffer_.size() < n) {
      // Closed before the whole body (a server killed mid-answer): no answer, status 0.
      if (!Fill()) return CutShort();
    }
    reply.body = buffer_.substr(0, n);
    buffer_.erase(0, std::min(n, buffer_.size()));
  } else if (Lower(reply.Header("transfer-encoding")) == "chunked") {
    for (;;) {
      size_t crlf;
      while ((crlf = buffer_.find("\r\n")) == std::string::npos) {
        if (!Fill()) return CutShort();
      }
      const size_t size = std::strtoull(buffer_.substr(0, crlf).c_str(), nullptr, 16);
      while (buffer_.size() < crlf + 2 + size + 2) {
        if (!Fill()) return CutShort();
      }
      reply.body += buffer_.substr(crlf + 2, size);
      buffer_.erase(0, crlf + 2 + size + 2);
      if (size == 0) break;
    }
  } else {
    while (Fill()) {
    }
    reply.body = buffer_;
    buffer_.clear();
    Close();
  }
  if (Lower(reply.Header("connection")) == "close") Close();
  return reply;
}

HttpReply HttpClient::CutShort() {
  Close();
  buffer_.clear();
  return HttpReply();
}

HttpReply HttpClient::Request(const std::string& method, const std::string& target,
                              const std::string& body, const std::vector<std::string>& headers) {
  std::string req = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  for (const std::string& h : headers)
    req += h + "\r\n";
  if (!body.empty() || method == "POST" || method == "PUT" || method == "PATCH") {
    req += "Content-Length: " + std::to_string(body.size()) + "\r\n";
  }
  req += "\r\n" + body;
  for (int attempt = 0; attempt < 2; ++attempt) {
    if (fd_ < 0 && !Connect()) return HttpReply{};
    if (!SendAll(req)) {
      Close();
      continue;
    }
    HttpReply reply = ReadReply(method == "HEAD");
    if (reply.status != 0) return reply;
    // The server closed an idle keep-alive connection: retry once on a new one.
    Close();
  }
  return HttpReply{};
}

HttpReply HttpClient::Raw(const std::string& bytes) {
  if (!Connect()) return HttpReply{};
  if (!SendAll(bytes)) {
    Close();
    return HttpReply{};
  }
  HttpReply reply = ReadReply(false);
  Close();
  return reply;
}

std::vector<std::pair<std::string, std::string>> HttpClient::Events(const std::string& target,
                                                                    const std::string& stop_event,
                                                                    double timeout_s) {
  std::vector<std::pair<std::string, std::string>> events;
  if (!Connect()) return events;
  if (!SendAll("GET " + target +
               " HTTP/1.1\r\nHost: 127.0.0.1\r\nAccept: text/event-stream\r\n\r\n")) {
    Close();
    return events;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  // Headers first.
  size_t end;
  while ((end = buffer_.find("\r\n\r\n")) == std::string::npos) {
    if (std::chrono::steady_clock::now() > deadline || !Fill()) {
      Close();
      return events;
    }
  }
  buffer_.erase(0, end + 4);
  // Then chunks, whose payloads are the event text; parse events from the joined payload.
  std::string text;
  bool finished = false;
  while (!finished && std::chrono::steady_clock::now() < deadline) {
    size_t crlf;
    while ((crlf = buffer_.find("\r\n")) == std::string::npos) {
      if (!Fill()) {
        finished = true;
        break;
      }
    }
    if (finished) break;
    const size_t size = std::strtoull(buffer_.substr(0, crlf).c_str(), nullptr, 16);
    while (buffer_.size() < crlf + 2 + size + 2) {
      if (!Fill()) {
        finished = true;
        break;
      }
    }
    if (finished) break;
    text += buffer_.substr(crlf + 2, size);
    buffer_.erase(0, crlf + 2 + size + 2);
    if (size == 0) finished = true;
    size_t blank;
    while ((blank = text.find("\n\n")) != std::string::npos) {
      const std::string block = text.substr(0, blank);
      text.erase(0, blank + 2);
      std::string name, data;
      size_t pos = 0;
      while (pos <= block.size()) {
        size_t nl = block.find('\n', pos);
        if (nl == std::string::npos) nl = block.size();
        const std::string line = block.substr(pos, nl - pos);
        if (line.rfind("event: ", 0) == 0) name = line.substr(7);
        if (line.rfind("data: ", 0) == 0) data += line.substr(6);
        pos = nl + 1;
      }
      if (name.empty()) continue;  // a comment (keep-alive)
      events.emplace_back(name, data);
      if (name == stop_event) finished = true;
    }
  }
  Close();
  return events;
}

}  // namespace dismantle::testing
