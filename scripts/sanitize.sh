#!/usr/bin/env bash
# Builds the project with a sanitizer and runs test suites under it.
# Usage: scripts/sanitize.sh asan|tsan [suite...]
#   asan: AddressSanitizer + UndefinedBehaviorSanitizer (any report aborts the test), in
#         build-asan/; tsan: ThreadSanitizer, in build-tsan/.
#   suites: test binaries of tests/CMakeLists.txt (core_tests api_tests db_tests server_tests
#           cli_tests physics_tests planning_tests motion_tests); default: the unit and server
#           suites, core_tests api_tests db_tests cli_tests server_tests.
# The server suites start the `dismantle` binary of the same build, so the server runs
# instrumented too. Exits non-zero when a build fails or a test fails (a sanitizer report
# fails its test). Environment: JOBS (default 2), CTEST_TIMEOUT (default 900 s).
set -euo pipefail

cd "$(dirname "$0")/.."

KIND="${1:-}"
shift || true
EXCLUDE='^$'
case "$KIND" in
  asan)
    FLAGS="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
    # Leaks are reported at exit; a report makes the process exit non-zero.
    export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1"
    export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
    ;;
  tsan)
    FLAGS="-fsanitize=thread -fno-omit-frame-pointer"
    export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:history_size=4:suppressions=$PWD/tests/tsan.supp"
    # Two tests time a burst of connections against the header deadline; TSan's slowdown
    # (5-15x) makes their timing meaningless. They run in the other builds.
    EXCLUDE="HostileHttpTest.BurstOf200ConnectsIsAnswered|SlowClientsTest.ThirtyTwoSlowClientsDoNotBlockAnotherClient"
    ;;
  *)
    echo "usage: scripts/sanitize.sh asan|tsan [suite...]" >&2
    exit 2
    ;;
esac

SUITES=("$@")
if [[ ${#SUITES[@]} -eq 0 ]]; then
  SUITES=(core_tests api_tests db_tests cli_tests server_tests)
fi
BUILD_DIR="build-${KIND}"
JOBS="${JOBS:-2}"
CTEST_TIMEOUT="${CTEST_TIMEOUT:-900}"

# RelWithDebInfo keeps the optimiser's view of the code (and the tests' speed) with line
# numbers in the reports; asserts stay on.
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DCMAKE_CXX_FLAGS="$FLAGS" -DCMAKE_C_FLAGS="$FLAGS" \
  -DCMAKE_EXE_LINKER_FLAGS="$FLAGS" -DCMAKE_SHARED_LINKER_FLAGS="$FLAGS" \
  -DDISMANTLE_WEB_TESTS=OFF -DDISMANTLE_BUILD_BENCH=OFF >/dev/null
cmake --build "$BUILD_DIR" -j"$JOBS" --target dismantle "${SUITES[@]}"

# Only the chosen suites' tests (each test is labelled with its binary).
labels=$(IFS='|'; echo "${SUITES[*]}")
ctest --test-dir "$BUILD_DIR" --output-on-failure -j"$JOBS" --timeout "$CTEST_TIMEOUT" \
  -L "^(${labels})\$" -E "$EXCLUDE"
