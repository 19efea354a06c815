#pragma once
// The `dismantle motion` subcommand: removal motions for a sequence of bodies of a scene file.

#include <cstdint>
#include <string>

namespace CLI {
class App;
}  // namespace CLI

namespace dismantle {

/// Arguments of `dismantle motion`.
struct MotionArgs {
  std::string scene_file;
  std::string sequence;  ///< comma-separated body ids, in removal order
  uint32_t seed = 1;
  bool json = false;
  int threads = 0;            ///< 0: the machine's cores
  double time_limit_s = 5.0;  ///< RRT wall-time budget per body
};

/// Registers the `motion` subcommand on `app`, filling `args` when parsed.
CLI::App* AddMotionSubcommand(CLI::App& app, MotionArgs* args);

/// Plans the removals and prints them (a summary, or `{"steps": [...]}` with --json). Returns
/// 0 when planning ran (even if a step found no motion), 2 for bad input, 1 for internal errors.
int RunMotionCommand(const MotionArgs& args);

}  // namespace dismantle
