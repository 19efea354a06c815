#pragma once
// RAII wrappers around libpq: a connection, a result, and parameters whose types are checked at
// compile time. Internal to db/: nothing outside the PostgreSQL store includes <libpq-fe.h>.
//
// Parameters are sent as text except bytea (Bytes), which is sent binary; results come back as
// text and bytea columns are decoded from PostgreSQL's hex form.

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <libpq-fe.h>

#include "core/common/error.h"

namespace dismantle::db::pg {

/// A bytea parameter.
struct Bytes {
  std::string_view bytes;
};
/// A text parameter sent as NULL when empty (optional foreign keys, unique keys).
struct TextOrNull {
  std::string_view text;
};
/// A text[] parameter (for `= ANY($n)`).
struct TextArray {
  const std::vector<std::string>* items;
};

/// The parameters of one statement, in order.
class Params {
 public:
  template <class... Args>
  explicit Params(const Args&... args) {
    (Add(args), ...);
  }
  int count() const { return static_cast<int>(values_.size()); }
  const char* const* values() const { return pointers_.data(); }
  const int* lengths() const { return lengths_.data(); }
  const int* formats() const { return formats_.data(); }

 private:
  void Add(int64_t v) { Push(std::to_string(v), 0); }
  void Add(int v) { Push(std::to_string(v), 0); }
  void Add(uint64_t v) { Push(std::to_string(static_cast<int64_t>(v)), 0); }
  void Add(bool v) { Push(v ? "true" : "false", 0); }
  void Add(double v);
  void Add(std::string_view v) { Push(std::string(v), 0); }
  void Add(const std::string& v) { Push(v, 0); }
  void Add(const char* v) { Push(v, 0); }
  void Add(Bytes v) { Push(std::string(v.bytes), 1); }
  void Add(TextOrNull v);
  void Add(TextArray v);
  void Push(std::string value, int format);

  // Each value is a std::string of its own (stable c_str()); pointers_ built after all pushes.
  std::vector<std::unique_ptr<std::string>> values_;
  std::vector<const char*> pointers_;
  std::vector<int> lengths_;
  std::vector<int> formats_;
};

struct ResultClearer {
  void operator()(PGresult* r) const { PQclear(r); }
};

/// The rows of a statement (text format).
class Rows {
 public:
  explicit Rows(PGresult* result) : result_(result) {}
  int size() const { return PQntuples(result_.get()); }
  bool empty() const { return size() == 0; }
  /// Rows changed by an INSERT, UPDATE or DELETE.
  int64_t affected() const;
  bool IsNull(int row, int column) const { return PQgetisnull(result_.get(), row, column) != 0; }
  std::string Text(int row, int column) const;
  int64_t Int64(int row, int column) const;
  int Int(int row, int column) const { return static_cast<int>(Int64(row, column)); }
  double Double(int row, int column) const;
  bool Bool(int row, int column) const;
  /// A bytea column, decoded.
  std::string Bytea(int row, int column) const;

 private:
  std::unique_ptr<PGresult, ResultClearer> result_;
};

struct ConnectionCloser {
  void operator()(PGconn* c) const { PQfinish(c); }
};

/// An Error for a failed statement (its SQLSTATE decides the code): unique violations are
/// kAlreadyExists, foreign keys kFailedPrecondition, a full disk kInsufficientStorage, lost
/// connections, shutdowns, deadlocks and serialization failures kUnavailable, the rest kInternal.
Error PgError(PGconn* conn, const PGresult* result, std::string_view what);

/// The session options of connections whose statements are planned once (a worker's; see
/// StoreOptions::generic_plans): generic plans, no sequential scan where an index or a place
/// serves, and no JIT compilation. A plan made for an empty table can only scan some tables
/// (schema_version): with sequential scans off its estimated cost passes jit_above_cost, and
/// each run compiled it (about 100 ms of the database's processor time at every worker's start).
inline constexpr const char* kOncePlannedSessionOptions =
    "-c plan_cache_mode=force_generic_plan -c enable_seqscan=off -c jit=off";

/// One connection to the database.
class Connection {
 public:
  /// Connects to `url` (a postgresql:// URL or a key=value string). Errors: kUnavailable.
  /// `server_options` are PostgreSQL's `options` (e.g. "-c plan_cache_mode=..."), a default
  /// that an `options` parameter of the URL replaces; they hold across Reset.
  static Result<Connection> Connect(const std::string& url, const std::string& server_options = "");

  /// Runs `sql` with `params`, as a statement prepared on this connection the first time it
  /// is seen (the server parses and plans it once). Errors: PgError.
  Result<Rows> Exec(std::string_view sql, const Params& params);
  template <class... Args>
  Result<Rows> Run(std::string_view sql, const Args&... args) {
    return Exec(sql, Params(args...));
  }
  /// Runs constant SQL that may hold several statements (schema); never pass data here.
  Result<void> ExecScript(const char* sql);

  /// True while the connection is usable.
  bool ok() const { return conn_ && PQstatus(conn_.get()) == CONNECTION_OK; }
  /// For an idle connection: reads what the server sent meanwhile (a restarting server says
  /// goodbye and closes) and returns ok(). One poll(2), no round trip.
  bool Alive();
  /// True if a transaction is open (or failed and not yet rolled back).
  bool in_transaction() const;
  /// Reconnects. Errors: kUnavailable.
  Result<void> Reset();
  PGconn* get() const { return conn_.get(); }

 private:
  explicit Connection(PGconn* conn) : conn_(conn) {}
  std::unique_ptr<PGconn, ConnectionCloser> conn_;
  std::map<std::string, std::string, std::less<>> prepared_;  // SQL -> statement name
};

/// True if `text` names a PostgreSQL database (postgresql:// or postgres://).
bool IsPostgresUrl(std::string_view text);
/// `url` with any password replaced by "***", for logs and messages.
std::string RedactUrl(const std::string& url);

}  // namespace dismantle::db::pg
