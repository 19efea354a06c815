#include "tests/support/test_postgres.h"

#include <cstdlib>
#include <fstream>
#include <memory>
#include <random>

#include <libpq-fe.h>

namespace dismantle::testing {
namespace {

struct Closer {
  void operator()(PGconn* c) const { PQfinish(c); }
};

std::string Trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ' || s.back() == '\r'))
    s.pop_back();
  return s;
}

}  // namespace

Result<std::string> TestPostgresUrl() {
  const char* dir = std::getenv("DISMANTLE_TEST_PG_DIR");
  if (dir == nullptr || *dir == '\0') {
    return Fail(ErrorCode::kUnavailable,
                "DISMANTLE_TEST_PG_DIR is not set: run the PostgreSQL tests under ctest, or start "
                "a server with scripts/pg-test-server.sh start DIR and set it to DIR");
  }
  std::ifstream in(std::string(dir) + "/url");
  std::string url;
  if (!std::getline(in, url) || url.empty()) {
    return Fail(ErrorCode::kUnavailable, std::string("no PostgreSQL test server: ") + dir +
                                             "/url is missing (did the postgres_server fixture "
                                             "fail? see its output)");
  }
  return Trim(url);
}

Result<std::string> PostgresQuery(const std::string& url, const std::string& sql) {
  std::unique_ptr<PGconn, Closer> conn(PQconnectdb(url.c_str()));
  if (PQstatus(conn.get()) != CONNECTION_OK) {
    return Fail(ErrorCode::kUnavailable,
                "cannot connect to " + url + ": " + Trim(PQerrorMessage(conn.get())));
  }
  PGresult* r = PQexec(conn.get(), sql.c_str());
  const ExecStatusType status = PQresultStatus(r);
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
    std::string message = Trim(PQresultErrorMessage(r));
    PQclear(r);
    return Fail(ErrorCode::kInternal, sql + ": " + message);
  }
  std::string out;
  if (status == PGRES_TUPLES_OK && PQntuples(r) > 0 && PQnfields(r) > 0) out = PQgetvalue(r, 0, 0);
  PQclear(r);
  return out;
}

Result<std::string> CreateTestDatabase() {
  auto url = TestPostgresUrl();
  if (!url) return url;
  std::random_device device;
  std::string name = "t";
  static constexpr char kHex[] = "0123456789abcdef";
  for (int i = 0; i < 16; ++i)
    name += kHex[device() % 16];
  auto made = PostgresQuery(*url, "CREATE DATABASE " + name);
  if (!made) return tl::unexpected(made.error());
  const size_t slash = url->rfind('/');
  return url->substr(0, slash + 1) + name;
}

Result<void> DropTestDatabase(const std::string& database_url) {
  auto url = TestPostgresUrl();
  if (!url) return tl::unexpected(url.error());
  const std::string name = database_url.substr(database_url.rfind('/') + 1);
  if (name.empty() || name.find_first_not_of("0123456789abcdeft") != std::string::npos) {
    return Fail(ErrorCode::kInvalidArgument, "not a test database: " + database_url);
  }
  auto dropped = PostgresQuery(*url, "DROP DATABASE IF EXISTS " + name + " WITH (FORCE)");
  if (!dropped) return tl::unexpected(dropped.error());
  return {};
}

}  // namespace dismantle::testing
