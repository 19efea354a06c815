#pragma once
// RAII wrappers around SQLite's C handles and a prepared statement whose every bind is checked.
// Internal to db/: nothing outside the store includes <sqlite3.h>.

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <utility>

#include <sqlite3.h>

#include "core/common/error.h"

namespace dismantle::db {

/// Closes a connection; sqlite3_close_v2 defers the close until the last statement is finalized.
struct ConnectionCloser {
  void operator()(sqlite3* db) const { sqlite3_close_v2(db); }
};
/// Finalizes a prepared statement.
struct StatementFinalizer {
  void operator()(sqlite3_stmt* stmt) const { sqlite3_finalize(stmt); }
};
using ConnectionPtr = std::unique_ptr<sqlite3, ConnectionCloser>;
using StatementPtr = std::unique_ptr<sqlite3_stmt, StatementFinalizer>;

/// An Error for the SQLite result code `rc` of `what` on `db` (which may be null): busy, I/O and
/// out-of-space failures are kUnavailable, unique/primary-key conflicts kAlreadyExists, foreign
/// keys kFailedPrecondition, the rest kInternal.
Error SqliteError(sqlite3* db, int rc, std::string_view what);

/// Opens `path` with `flags` (SQLITE_OPEN_*), extended result codes on.
Result<ConnectionPtr> OpenConnection(const std::string& path, int flags);

/// Runs constant SQL without parameters (pragmas, BEGIN, COMMIT, schema). Never pass data here.
Result<void> Exec(sqlite3* db, const char* sql);

/// A blob parameter (a text parameter is a std::string_view).
struct Blob {
  std::string_view bytes;
};
/// A text parameter bound as NULL when empty (optional foreign keys, unique keys).
struct TextOrNull {
  std::string_view text;
};

/// A prepared statement. Bind() binds all parameters at once, checking each bind and the count;
/// Step() returns true while there is a row. Values are copied at bind time (SQLITE_TRANSIENT),
/// so temporaries may be passed.
class Statement {
 public:
  /// Prepares `sql` on `db`. Errors: kInternal (syntax, unknown table).
  static Result<Statement> Prepare(sqlite3* db, std::string_view sql);

  /// Binds `args` to parameters 1..n; n must equal the statement's parameter count.
  template <class... Args>
  Result<void> Bind(const Args&... args) {
    if (static_cast<int>(sizeof...(Args)) != sqlite3_bind_parameter_count(stmt_.get())) {
      return Fail(ErrorCode::kInternal, "wrong number of SQL parameters for: " + sql());
    }
    int index = 0;
    int rc = SQLITE_OK;
    // Stops at the first failing bind (the fold short-circuits on ||).
    (void)((rc = BindOne(++index, args), rc != SQLITE_OK) || ...);
    if (rc != SQLITE_OK) return tl::unexpected(SqliteError(db_, rc, "bind " + sql()));
    return {};
  }

  /// Steps once: true if a row is available, false when done.
  Result<bool> Step();
  /// Steps to the end, for statements that return no rows.
  Result<void> Run();

  bool IsNull(int column) const;
  int64_t Int64(int column) const;
  int Int(int column) const { return static_cast<int>(Int64(column)); }
  double Double(int column) const;
  std::string Text(int column) const;
  std::string BlobBytes(int column) const;

  /// The SQL text, for messages.
  std::string sql() const;

 private:
  Statement(sqlite3* db, StatementPtr stmt) : db_(db), stmt_(std::move(stmt)) {}

  int BindOne(int index, int64_t value);
  int BindOne(int index, int value) { return BindOne(index, static_cast<int64_t>(value)); }
  int BindOne(int index, double value);
  int BindOne(int index, std::string_view text);
  int BindOne(int index, const std::string& text) { return BindOne(index, std::string_view(text)); }
  int BindOne(int index, const char* text) { return BindOne(index, std::string_view(text)); }
  int BindOne(int index, Blob blob);
  int BindOne(int index, TextOrNull text);

  sqlite3* db_ = nullptr;
  StatementPtr stmt_;
};

}  // namespace dismantle::db
