#pragma once
// The `dismantle` command line: subcommands check, import-asap (and later plan, serve).

namespace dismantle {

/// Parses the command line, runs the subcommand and returns the process exit code.
int RunCli(int argc, char** argv);

}  // namespace dismantle
