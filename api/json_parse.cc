#include "api/json_parse.h"

#include <unordered_set>
#include <vector>

namespace dismantle {

using json = nlohmann::json;

std::string EscapePointerToken(const std::string& token) {
  std::string out;
  for (char ch : token) {
    if (ch == '~') {
      out += "~0";
    } else if (ch == '/') {
      out += "~1";
    } else {
      out += ch;
    }
  }
  return out;
}

namespace {

constexpr const char* kTooDeep = "JSON nesting deeper than 64 levels";
constexpr const char* kSyntax = "JSON syntax error at byte ";
constexpr const char* kBadValue = "bad JSON value: ";
constexpr const char* kNul = "a string with a NUL character (\\u0000)";

// Thrown by the parser callback and caught in ParseJson; never leaves this file.
struct JsonRejection {
  std::string pointer;
  std::string detail;
};

// Tracks where the parser is, so that depth, duplicate-key and overflow errors name a pointer.
class PathTracker {
 public:
  explicit PathTracker(bool allow_nul) : allow_nul_(allow_nul) {}

  bool OnEvent(int /*depth*/, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        // Checked before pushing, so that the pointer names the container that is too deep.
        if (frames_.size() >= static_cast<size_t>(kMaxJsonDepth)) {
          throw JsonRejection{Pointer(), kTooDeep};
        }
        frames_.push_back(Frame{event == json::parse_event_t::array_start, 0, {}, {}});
        break;
      case json::parse_event_t::key: {
        Frame& top = frames_.back();
        top.key = parsed.get<std::string>();
        if (!top.keys.insert(top.key).second) {
          throw JsonRejection{Pointer(), "duplicate key \"" + top.key + "\""};
        }
        if (!allow_nul_ && top.key.find('\0') != std::string::npos) {
          throw JsonRejection{Pointer(), kNul};
        }
        break;
      }
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        frames_.pop_back();
        CompleteElement();
        break;
      case json::parse_event_t::value:
        // PostgreSQL's text holds no NUL (a name with one would be cut short there).
        if (!allow_nul_ && parsed.is_string() &&
            parsed.get_ref<const std::string&>().find('\0') != std::string::npos) {
          throw JsonRejection{Pointer(), kNul};
        }
        CompleteElement();
        break;
    }
    return true;
  }

  /// The pointer of the value being parsed now.
  std::string Pointer() const {
    std::string out;
    for (const Frame& f : frames_) {
      out += f.is_array ? "/" + std::to_string(f.count) : "/" + EscapePointerToken(f.key);
    }
    return out;
  }

 private:
  struct Frame {
    bool is_array;
    size_t count;  // completed elements of an array
    std::string key;
    std::unordered_set<std::string> keys;
  };
  void CompleteElement() {
    if (!frames_.empty() && frames_.back().is_array) ++frames_.back().count;
  }
  std::vector<Frame> frames_;
  bool allow_nul_;
};

}  // namespace

Result<json> ParseJson(std::string_view text, const std::string& prefix, bool allow_nul) {
  PathTracker tracker(allow_nul);
  try {
    json::parser_callback_t cb = [&tracker](int depth, json::parse_event_t event, json& parsed) {
      return tracker.OnEvent(depth, event, parsed);
    };
    return json::parse(text.begin(), text.end(), cb);
  } catch (const JsonRejection& r) {
    return FailField(prefix + r.pointer, r.detail);
  } catch (const json::parse_error& e) {
    const std::string detail = kSyntax + std::to_string(e.byte) + ": " + e.what();
    return FailField(prefix, detail);
  } catch (const json::exception& e) {
    // out_of_range.406: a number such as 1e400 that does not fit a double.
    return FailField(prefix + tracker.Pointer(), std::string(kBadValue) + e.what());
  }
}

bool IsJsonSyntaxError(const Error& error) {
  if (error.violations.size() != 1) return false;
  const std::string& d = error.violations[0].detail;
  return d == kTooDeep || d.rfind(kSyntax, 0) == 0 || d.rfind(kBadValue, 0) == 0;
}

}  // namespace dismantle
