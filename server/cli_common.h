#pragma once
// What every `dismantle` subcommand shares: exit codes, error reporting, files and scenes.

#include <filesystem>
#include <string>
#include <vector>

#include "api/scene_json.h"
#include "core/common/error.h"
#include "core/scene/scene.h"

namespace dismantle {

inline constexpr int kExitOk = 0;        ///< ran; a verdict or a result was printed
inline constexpr int kExitInternal = 1;  ///< something inside failed
inline constexpr int kExitBadInput = 2;  ///< the input was refused
/// `check` ran but could not decide (the integration failed or ran out of budget).
inline constexpr int kExitUndecided = 3;

/// The bytes of a file. Errors: kNotFound.
Result<std::string> ReadFile(const std::filesystem::path& path);

/// Prints "error: ..." to stderr and returns the exit code of the error's kind.
int ReportError(const Error& error);

/// Resolves mesh files relative to `base` (the scene file's folder); mesh ids need the
/// server's store and are refused.
MeshResolver FileResolver(const std::filesystem::path& base);

/// Parses a comma-separated list of body ids given to `flag` ("3,1,2"; empty items skipped).
/// Errors: kInvalidArgument naming `flag` for an item that is not an id, or an empty list.
Result<std::vector<int>> ParseIdList(const std::string& list, const std::string& flag);

/// Reads and validates a scene file, its mesh files resolved relative to it.
Result<Scene> LoadScene(const std::string& file);

}  // namespace dismantle
