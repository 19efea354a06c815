#!/usr/bin/env bash
# The test command: installs the Debian packages (with Node.js and Chromium for the browser
# tests) and the npm packages, configures a Release build with warnings as errors in build-ci/,
# builds it and runs every test with ctest: GoogleTest suites and the viewer's node --test
# suite. Works alone on a fresh Debian 12.
# Environment: BUILD_DIR (default build-ci), JOBS (default 2), CTEST_TIMEOUT (default 900 s),
# SKIP_DEPS=1 to skip the package installation (Debian and npm).
set -euo pipefail

cd "$(dirname "$0")/.."

BUILD_DIR="${BUILD_DIR:-build-ci}"
JOBS="${JOBS:-2}"
CTEST_TIMEOUT="${CTEST_TIMEOUT:-900}"

# Runs one phase and prints how long it took, so a slow CI run shows where the time went.
phase() {
  local name="$1"
  shift
  echo "==> ${name}: $*"
  local start=$SECONDS
  local rc=0
  "$@" || rc=$?
  echo "==> ${name}: $((SECONDS - start)) s (exit ${rc})"
  return "$rc"
}

if [[ "${SKIP_DEPS:-0}" != "1" ]]; then
  phase install-deps env DISMANTLE_WITH_BROWSER=1 scripts/install-deps.sh
  phase npm-deps scripts/npm-deps.sh
fi
phase configure cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DDISMANTLE_WERROR=ON
phase build cmake --build "$BUILD_DIR" -j"$JOBS"
phase ctest ctest --test-dir "$BUILD_DIR" --output-on-failure -j"$JOBS" --timeout "$CTEST_TIMEOUT"
