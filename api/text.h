#pragma once
// Client bytes that go into the store as text. PostgreSQL's text holds only valid UTF-8
// without NUL bytes (SQLite holds any bytes): a path segment, a query parameter or a header
// that is not such text names nothing stored, and is refused before the store sees it, the
// same way on both stores.

#include <string_view>

namespace dismantle::api {

/// Whether `s` is valid UTF-8 (no overlong forms, surrogates or code points past U+10FFFF)
/// without a NUL byte.
bool IsStorableText(std::string_view s);

/// Whether `s` is an RFC 8941 String's content: printable ASCII (0x20 to 0x7E), the form of
/// an Idempotency-Key.
bool IsPrintableAscii(std::string_view s);

}  // namespace dismantle::api
