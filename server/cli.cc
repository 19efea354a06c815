#include "server/cli.h"

#include <cstdio>

namespace dismantle {

int RunCli(int argc, char** argv) {
  (void)argc;
  (void)argv;
  std::fprintf(stderr, "dismantle: not yet\n");
  return 2;
}

}  // namespace dismantle
