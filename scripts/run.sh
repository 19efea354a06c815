#!/usr/bin/env bash
# The main job: installs the packages (Debian's, and the npm packages of the viewer), builds the
# `dismantle` binary (Release, build/) and runs the server on http://127.0.0.1:8080/ with the
# example scenes loaded (data/dismantle.db keeps them between runs); the viewer is at /.
# Extra arguments go to `dismantle serve` (e.g. --port 0, --workers 2).
set -euo pipefail

cd "$(dirname "$0")/.."

if [[ "${SKIP_DEPS:-0}" != 1 ]]; then
  DISMANTLE_WITH_NODE=1 scripts/install-deps.sh
  scripts/npm-deps.sh
fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target dismantle

mkdir -p data
# The CAD examples name their OBJ files in ../shared/data, outside examples/.
roots=()
[[ -d ../shared/data ]] && roots=(--load-mesh-root ../shared/data)
exec build/dismantle serve --db data/dismantle.db --load examples/*.json "${roots[@]}" "$@"
