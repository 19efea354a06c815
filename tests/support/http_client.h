#pragma once
// A small blocking HTTP/1.1 client over loopback sockets for tests and benchmarks: exact bytes
// on the wire (so hostile requests can be sent as written), Content-Length and chunked replies.

#include <chrono>
#include <map>
#include <string>
#include <vector>

namespace dismantle::testing {

struct HttpReply {
  int status = 0;  ///< 0 when the connection failed or closed without an answer
  std::multimap<std::string, std::string> headers;  ///< names lower-case
  std::string body;
  std::string Header(const std::string& name) const;
};

/// One connection (kept alive between requests; reopened when the server closed it).
class HttpClient {
 public:
  explicit HttpClient(int port, double timeout_s = 30.0);
  ~HttpClient();
  HttpClient(const HttpClient&) = delete;
  HttpClient& operator=(const HttpClient&) = delete;

  /// Sends a request with Content-Length (when `body` is non-empty or the method has a body)
  /// and the given extra headers ("Name: value" lines without CRLF).
  HttpReply Request(const std::string& method, const std::string& target,
                    const std::string& body = "", const std::vector<std::string>& headers = {});
  HttpReply Get(const std::string& target) { return Request("GET", target); }
  HttpReply Post(const std::string& target, const std::string& body,
                 const std::vector<std::string>& headers = {"Content-Type: application/json"}) {
    return Request("POST", target, body, headers);
  }
  /// Sends `bytes` exactly as given on a fresh connection and reads one reply.
  HttpReply Raw(const std::string& bytes);
  /// Reads a server-sent event stream until `stop_event` arrives, the stream ends or the
  /// timeout passes; returns the events as (name, data) pairs.
  std::vector<std::pair<std::string, std::string>> Events(const std::string& target,
                                                          const std::string& stop_event,
                                                          double timeout_s);

 private:
  bool Connect();
  void Close();
  bool SendAll(const std::string& bytes);
  HttpReply ReadReply(bool head);
  bool Fill();  // reads more bytes into buffer_; false on EOF/timeout
  // An answer cut short (closed or timed out mid-body): closes, and is no answer (status 0).
  HttpReply CutShort();

  int port_;
  double timeout_s_;
  int fd_ = -1;
  std::string buffer_;
};

}  // namespace dismantle::testing
