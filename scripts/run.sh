#!/usr/bin/env bash
# The main job: installs the packages, builds the `dismantle` binary (Release, build/) and checks
# the example tower twice, once readable and once as JSON.
set -euo pipefail

cd "$(dirname "$0")/.."

scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target dismantle

build/dismantle check examples/tower.json
build/dismantle check examples/tower.json --json
