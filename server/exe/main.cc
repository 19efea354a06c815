#include "server/cli.h"

int main(int argc, char** argv) {
  return dismantle::RunCli(argc, argv);
}
