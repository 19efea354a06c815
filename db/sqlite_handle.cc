#include "db/sqlite_handle.h"

namespace dismantle::db {

Error SqliteError(sqlite3* db, int rc, std::string_view what) {
  ErrorCode code = ErrorCode::kInternal;
  switch (rc & 0xff) {
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
    case SQLITE_IOERR:
    case SQLITE_CANTOPEN:
    case SQLITE_NOMEM:
    case SQLITE_READONLY: code = ErrorCode::kUnavailable; break;
    case SQLITE_FULL: code = ErrorCode::kInsufficientStorage; break;
    case SQLITE_CONSTRAINT:
      if (rc == SQLITE_CONSTRAINT_PRIMARYKEY || rc == SQLITE_CONSTRAINT_UNIQUE) {
        code = ErrorCode::kAlreadyExists;
      } else if (rc == SQLITE_CONSTRAINT_FOREIGNKEY) {
        code = ErrorCode::kFailedPrecondition;
      }
      break;
    default: break;
  }
  std::string message(what);
  message += ": ";
  // The connection's message is specific ("UNIQUE constraint failed: jobs.idempotency_key")
  // only while it still describes `rc`.
  if (db != nullptr && sqlite3_extended_errcode(db) == rc) {
    message += sqlite3_errmsg(db);
  } else {
    message += sqlite3_errstr(rc);
  }
  message += " (sqlite " + std::to_string(rc) + ")";
  return Error{code, std::move(message), {}};
}

Result<ConnectionPtr> OpenConnection(const std::string& path, int flags) {
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  // sqlite3_open_v2 returns a handle even on failure (for the message); own it either way.
  ConnectionPtr db(raw);
  if (rc != SQLITE_OK) return tl::unexpected(SqliteError(db.get(), rc, "open " + path));
  sqlite3_extended_result_codes(db.get(), 1);
  return db;
}

Result<void> Exec(sqlite3* db, const char* sql) {
  char* message = nullptr;
  const int rc = sqlite3_exec(db, sql, nullptr, nullptr, &message);
  sqlite3_free(message);
  if (rc != SQLITE_OK) return tl::unexpected(SqliteError(db, rc, sql));
  return {};
}

Result<Statement> Statement::Prepare(sqlite3* db, std::string_view sql) {
  sqlite3_stmt* raw = nullptr;
  const int rc = sqlite3_prepare_v2(db, sql.data(), static_cast<int>(sql.size()), &raw, nullptr);
  StatementPtr stmt(raw);
  if (rc != SQLITE_OK) {
    return tl::unexpected(SqliteError(db, rc, "prepare " + std::string(sql)));
  }
  if (stmt == nullptr) return Fail(ErrorCode::kInternal, "empty SQL statement");
  return Statement(db, std::move(stmt));
}

Result<bool> Statement::Step() {
  const int rc = sqlite3_step(stmt_.get());
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  return tl::unexpected(SqliteError(db_, rc, sql()));
}

Result<void> Statement::Run() {
  for (;;) {
    Result<bool> row = Step();
    if (!row) return tl::unexpected(row.error());
    if (!*row) return {};
  }
}

bool Statement::IsNull(int column) const {
  return sqlite3_column_type(stmt_.get(), column) == SQLITE_NULL;
}
int64_t Statement::Int64(int column) const {
  return sqlite3_column_int64(stmt_.get(), column);
}
double Statement::Double(int column) const {
  return sqlite3_column_double(stmt_.get(), column);
}

std::string Statement::Text(int column) const {
  const unsigned char* text = sqlite3_column_text(stmt_.get(), column);
  if (text == nullptr) return {};
  const int size = sqlite3_column_bytes(stmt_.get(), column);
  return std::string(reinterpret_cast<const char*>(text), static_cast<size_t>(size));
}

std::string Statement::BlobBytes(int column) const {
  // column_blob before column_bytes, as the SQLite documentation requires.
  const void* blob = sqlite3_column_blob(stmt_.get(), column);
  const int size = sqlite3_column_bytes(stmt_.get(), column);
  if (blob == nullptr || size <= 0) return {};
  return std::string(static_cast<const char*>(blob), static_cast<size_t>(size));
}

std::string Statement::sql() const {
  const char* text = sqlite3_sql(stmt_.get());
  return text == nullptr ? std::string() : std::string(text);
}

int Statement::BindOne(int index, int64_t value) {
  return sqlite3_bind_int64(stmt_.get(), index, value);
}
int Statement::BindOne(int index, double value) {
  return sqlite3_bind_double(stmt_.get(), index, value);
}
int Statement::BindOne(int index, std::string_view text) {
  // A null pointer would bind NULL, not "": an empty view may have data() == nullptr.
  const char* data = text.data() != nullptr ? text.data() : "";
  return sqlite3_bind_text64(stmt_.get(), index, data, text.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
}
int Statement::BindOne(int index, Blob blob) {
  if (blob.bytes.empty()) return sqlite3_bind_zeroblob(stmt_.get(), index, 0);
  return sqlite3_bind_blob64(stmt_.get(), index, blob.bytes.data(), blob.bytes.size(),
                             SQLITE_TRANSIENT);
}
int Statement::BindOne(int index, TextOrNull text) {
  if (text.text.empty()) return sqlite3_bind_null(stmt_.get(), index);
  return BindOne(index, text.text);
}

}  // namespace dismantle::db
