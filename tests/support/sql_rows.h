#pragma once
// Reading a server's SQLite database from outside, as an operator would: read-only, with a
// busy timeout, every value as text. For end-to-end tests and benchmarks that check what the
// real server stored.

#include <string>
#include <vector>

namespace dismantle::testing {

/// Rows of `sql` on the database at `path` opened read-only, columns joined by '|' (NULL as
/// "NULL"); one "error: ..." row if it cannot be opened or the statement fails.
std::vector<std::string> Sql(const std::string& path, const std::string& sql);

}  // namespace dismantle::testing
