#pragma once
// Text from clients and files as it may appear in a log line.

#include <string>
#include <string_view>

namespace dismantle {

/// `text` with control bytes (a decoded %0A, an escape sequence) and backslashes as \xNN, so
/// that no one can forge or garble log lines, cut to `max_bytes` ("..." marks the cut).
std::string Printable(std::string_view text, size_t max_bytes = 300);

}  // namespace dismantle
