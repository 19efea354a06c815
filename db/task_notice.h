#pragma once
// The payload of a task notification (PostgreSQL NOTIFY on dismantle_tasks): the outcomes that
// one CompleteTasks stored, so that the plans waiting for them read them from the notification
// instead of querying the tasks table after every batch. Internal to db/.
//
// Format: segments "<check key>:<outcome>,<outcome>..." joined by ';', an outcome being
// "<mask>.<verdict><statics>" (EncodeVerdict digit, 0 or 1; then "c" for a stable one whose
// children went out with it, TaskOutcome::with_children) or "<mask>.e" for a failed check
// (its error is read from the table). An empty payload tells only that tasks changed.

#include <cstddef>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "db/store.h"

namespace dismantle::db {

/// NOTIFY refuses payloads of 8000 bytes or more.
inline constexpr size_t kMaxNoticeBytes = 7900;

/// The payloads that carry `outcomes`, each at most `max_bytes` long (several for a large
/// batch).
std::vector<std::string> EncodeTaskNotices(const std::vector<TaskOutcome>& outcomes,
                                           size_t max_bytes = kMaxNoticeBytes);

/// What one payload told, by check key.
struct TaskNotice {
  std::map<std::string, std::vector<TaskOutcome>> outcomes;  ///< verdicts carried
  /// Keys with an outcome the payload did not carry (a failed check), or every key ("") when
  /// the payload is empty or malformed: their plans look the outcomes up.
  std::vector<std::string> look_up;
};

/// Parses EncodeTaskNotices' payloads. A malformed one (another version) asks for a look-up of
/// every key.
TaskNotice DecodeTaskNotice(std::string_view payload);

}  // namespace dismantle::db
