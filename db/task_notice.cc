#include "db/task_notice.h"

#include <charconv>

#include "db/codec.h"

namespace dismantle::db {
namespace {

std::string EncodeOutcome(const TaskOutcome& o) {
  std::string s = std::to_string(static_cast<int64_t>(o.mask));
  s += '.';
  if (!o.error.empty()) return s + 'e';
  s += static_cast<char>('0' + EncodeVerdict(o.verdict));
  s += o.decided_by_statics ? '1' : '0';
  if (o.with_children && o.verdict == Verdict::kStable) s += 'c';
  return s;
}

// Parses one "<mask>.<verdict><statics>[c]" or "<mask>.e" into `out` (error set for "e").
bool DecodeOutcome(std::string_view text, TaskOutcome* out) {
  const size_t dot = text.find('.');
  if (dot == std::string_view::npos || dot == 0) return false;
  int64_t mask = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + dot, mask);
  if (ec != std::errc() || end != text.data() + dot) return false;
  out->mask = static_cast<uint64_t>(mask);
  const std::string_view rest = text.substr(dot + 1);
  if (rest == "e") {
    out->error = "see the table";
    return true;
  }
  if ((rest.size() != 2 && (rest.size() != 3 || rest[2] != 'c')) ||
      (rest[1] != '0' && rest[1] != '1')) {
    return false;
  }
  auto verdict = DecodeVerdict(rest[0] - '0');
  if (!verdict) return false;
  out->verdict = *verdict;
  out->decided_by_statics = rest[1] == '1';
  out->with_children = rest.size() == 3 && *verdict == Verdict::kStable;
  return true;
}

}  // namespace

std::vector<std::string> EncodeTaskNotices(const std::vector<TaskOutcome>& outcomes,
                                           size_t max_bytes) {
  std::vector<std::string> payloads;
  std::string payload, key;
  for (const TaskOutcome& o : outcomes) {
    const std::string item = EncodeOutcome(o);
    const bool same_key = !payload.empty() && key == o.check_key;
    const size_t added = same_key ? item.size() + 1 : o.check_key.size() + item.size() + 2;
    if (!payload.empty() && payload.size() + added > max_bytes) {
      payloads.push_back(std::move(payload));
      payload.clear();
    }
    if (!payload.empty() && key == o.check_key) {
      payload += ',';
    } else {
      if (!payload.empty()) payload += ';';
      payload += o.check_key;
      payload += ':';
      key = o.check_key;
    }
    payload += item;
  }
  if (!payload.empty()) payloads.push_back(std::move(payload));
  return payloads;
}

TaskNotice DecodeTaskNotice(std::string_view payload) {
  TaskNotice notice;
  auto malformed = [] {
    TaskNotice all;
    all.look_up.push_back("");
    return all;
  };
  if (payload.empty()) return malformed();
  while (!payload.empty()) {
    const size_t end = std::min(payload.find(';'), payload.size());
    const std::string_view segment = payload.substr(0, end);
    payload.remove_prefix(std::min(end + 1, payload.size()));
    const size_t colon = segment.find(':');
    if (colon == std::string_view::npos || colon == 0) return malformed();
    const std::string key(segment.substr(0, colon));
    std::string_view items = segment.substr(colon + 1);
    bool failed = false;
    while (!items.empty()) {
      const size_t comma = std::min(items.find(','), items.size());
      TaskOutcome o;
      o.check_key = key;
      if (!DecodeOutcome(items.substr(0, comma), &o)) return malformed();
      items.remove_prefix(std::min(comma + 1, items.size()));
      if (!o.error.empty()) {
        failed = true;
        continue;
      }
      notice.outcomes[key].push_back(std::move(o));
    }
    if (failed) notice.look_up.push_back(key);
  }
  return notice;
}

}  // namespace dismantle::db
