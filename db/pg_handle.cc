#include "db/pg_handle.h"

#include <poll.h>

#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace dismantle::db::pg {

void Params::Add(double v) {
  char text[64];
  // %.17g round-trips every double.
  std::snprintf(text, sizeof(text), "%.17g", v);
  Push(text, 0);
}

void Params::Add(TextOrNull v) {
  if (v.text.empty()) {
    values_.push_back(nullptr);
    pointers_.push_back(nullptr);
    lengths_.push_back(0);
    formats_.push_back(0);
    return;
  }
  Push(std::string(v.text), 0);
}

void Params::Add(TextArray v) {
  // An array literal: {"a","b"} with quotes and backslashes escaped.
  std::string text = "{";
  for (size_t i = 0; i < v.items->size(); ++i) {
    if (i > 0) text += ',';
    text += '"';
    for (char ch : (*v.items)[i]) {
      if (ch == '"' || ch == '\\') text += '\\';
      text += ch;
    }
    text += '"';
  }
  text += '}';
  Push(std::move(text), 0);
}

void Params::Push(std::string value, int format) {
  values_.push_back(std::make_unique<std::string>(std::move(value)));
  pointers_.push_back(values_.back()->c_str());
  lengths_.push_back(static_cast<int>(values_.back()->size()));
  formats_.push_back(format);
}

int64_t Rows::affected() const {
  const char* n = PQcmdTuples(result_.get());
  return n == nullptr || *n == '\0' ? 0 : std::strtoll(n, nullptr, 10);
}

std::string Rows::Text(int row, int column) const {
  const char* v = PQgetvalue(result_.get(), row, column);
  return std::string(v, static_cast<size_t>(PQgetlength(result_.get(), row, column)));
}

int64_t Rows::Int64(int row, int column) const {
  const char* v = PQgetvalue(result_.get(), row, column);
  const char* end = v + PQgetlength(result_.get(), row, column);
  int64_t out = 0;
  std::from_chars(v, end, out);
  return out;
}

double Rows::Double(int row, int column) const {
  return std::strtod(PQgetvalue(result_.get(), row, column), nullptr);
}

bool Rows::Bool(int row, int column) const {
  const char* v = PQgetvalue(result_.get(), row, column);
  return v != nullptr && v[0] == 't';
}

std::string Rows::Bytea(int row, int column) const {
  size_t length = 0;
  unsigned char* raw = PQunescapeBytea(
      reinterpret_cast<const unsigned char*>(PQgetvalue(result_.get(), row, column)), &length);
  if (raw == nullptr) return std::string();
  std::string out(reinterpret_cast<const char*>(raw), length);
  PQfreemem(raw);
  return out;
}

Error PgError(PGconn* conn, const PGresult* result, std::string_view what) {
  const char* state = result != nullptr ? PQresultErrorField(result, PG_DIAG_SQLSTATE) : nullptr;
  std::string message = result != nullptr ? PQresultErrorMessage(result) : "";
  if (message.empty() && conn != nullptr) message = PQerrorMessage(conn);
  while (!message.empty() && (message.back() == '\n' || message.back() == ' '))
    message.pop_back();
  const std::string sqlstate = state != nullptr ? state : "";
  ErrorCode code = ErrorCode::kInternal;
  if (sqlstate == "23505") {
    code = ErrorCode::kAlreadyExists;
  } else if (sqlstate == "23503") {
    code = ErrorCode::kFailedPrecondition;
  } else if (sqlstate == "53100") {
    code = ErrorCode::kInsufficientStorage;
  } else if (sqlstate.rfind("08", 0) == 0 || sqlstate.rfind("53", 0) == 0 ||
             sqlstate.rfind("57", 0) == 0 || sqlstate == "40001" || sqlstate == "40P01" ||
             sqlstate.empty() || (conn != nullptr && PQstatus(conn) != CONNECTION_OK)) {
    // No SQLSTATE at all means libpq itself failed: the connection is gone.
    code = ErrorCode::kUnavailable;
  }
  std::string text(what);
  text += ": ";
  text += message.empty() ? "the database did not answer" : message;
  return Error{code, std::move(text), {}};
}

Result<Connection> Connection::Connect(const std::string& url, const std::string& server_options) {
  // Keywords before dbname are defaults that the URL may override; a dead peer is noticed by
  // TCP keepalives within about 25 s.
  const char* keys[] = {"connect_timeout",
                        "keepalives_idle",
                        "keepalives_interval",
                        "keepalives_count",
                        "application_name",
                        "options",
                        "dbname",
                        nullptr};
  const char* values[] = {"5",         "10",   "5", "3", "dismantle", server_options.c_str(),
                          url.c_str(), nullptr};
  PGconn* conn = PQconnectdbParams(keys, values, 1);
  if (conn == nullptr) return Fail(ErrorCode::kUnavailable, "out of memory connecting");
  Connection c(conn);
  if (PQstatus(conn) != CONNECTION_OK) {
    std::string message = PQerrorMessage(conn);
    while (!message.empty() && (message.back() == '\n' || message.back() == ' '))
      message.pop_back();
    return Fail(ErrorCode::kUnavailable,
                "cannot connect to PostgreSQL at " + RedactUrl(url) + ": " + message);
  }
  // Warnings and notices (e.g. "relation already exists, skipping") stay out of stderr.
  PQsetNoticeProcessor(
      conn, [](void*, const char*) {}, nullptr);
  return c;
}

Result<Rows> Connection::Exec(std::string_view sql, const Params& params) {
  auto it = prepared_.find(sql);
  if (it == prepared_.end()) {
    const std::string text(sql);
    const std::string name = "s" + std::to_string(prepared_.size());
    PGresult* p = PQprepare(conn_.get(), name.c_str(), text.c_str(), params.count(), nullptr);
    if (p == nullptr || PQresultStatus(p) != PGRES_COMMAND_OK) {
      Error e = PgError(conn_.get(), p, text.substr(0, 80));
      PQclear(p);
      return tl::unexpected(std::move(e));
    }
    PQclear(p);
    it = prepared_.emplace(text, name).first;
  }
  PGresult* r = PQexecPrepared(conn_.get(), it->second.c_str(), params.count(), params.values(),
                               params.lengths(), params.formats(), 0);
  const std::string_view text = it->first;
  const ExecStatusType status = r != nullptr ? PQresultStatus(r) : PGRES_FATAL_ERROR;
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
    Error e = PgError(conn_.get(), r, text.substr(0, 80));
    PQclear(r);
    return tl::unexpected(std::move(e));
  }
  return Rows(r);
}

Result<void> Connection::ExecScript(const char* sql) {
  PGresult* r = PQexec(conn_.get(), sql);
  const ExecStatusType status = r != nullptr ? PQresultStatus(r) : PGRES_FATAL_ERROR;
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
    Error e = PgError(conn_.get(), r, "script");
    PQclear(r);
    return tl::unexpected(std::move(e));
  }
  PQclear(r);
  return {};
}

bool Connection::Alive() {
  if (!ok()) return false;
  pollfd p{PQsocket(conn_.get()), POLLIN, 0};
  if (::poll(&p, 1, 0) > 0) {
    if (PQconsumeInput(conn_.get()) == 0) return false;
    // Notifications are not listened for on pooled connections; drop any.
    while (PGnotify* note = PQnotifies(conn_.get()))
      PQfreemem(note);
  }
  return ok();
}

bool Connection::in_transaction() const {
  const PGTransactionStatusType s = PQtransactionStatus(conn_.get());
  return s == PQTRANS_INTRANS || s == PQTRANS_INERROR || s == PQTRANS_ACTIVE;
}

Result<void> Connection::Reset() {
  prepared_.clear();  // statements belong to the session that prepared them
  PQreset(conn_.get());
  if (PQstatus(conn_.get()) != CONNECTION_OK) {
    std::string message = PQerrorMessage(conn_.get());
    while (!message.empty() && (message.back() == '\n' || message.back() == ' '))
      message.pop_back();
    return Fail(ErrorCode::kUnavailable, "the database is unreachable: " + message);
  }
  PQsetNoticeProcessor(
      conn_.get(), [](void*, const char*) {}, nullptr);
  return {};
}

bool IsPostgresUrl(std::string_view text) {
  return text.rfind("postgresql://", 0) == 0 || text.rfind("postgres://", 0) == 0;
}

std::string RedactUrl(const std::string& url) {
  // scheme://user:password@host/...: the password is between the first ':' after the scheme
  // and the last '@' before the path.
  const size_t scheme = url.find("://");
  if (scheme == std::string::npos) return url;
  const size_t start = scheme + 3;
  const size_t slash = url.find('/', start);
  const size_t at = url.rfind('@', slash == std::string::npos ? std::string::npos : slash);
  if (at == std::string::npos || at < start) return url;
  const size_t colon = url.find(':', start);
  if (colon == std::string::npos || colon > at) return url;
  return url.substr(0, colon + 1) + "***" + url.substr(at);
}

}  // namespace dismantle::db::pg
