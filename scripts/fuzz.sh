#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz) with clang in build-fuzz/ and runs each for a while.
# Usage: scripts/fuzz.sh [seconds-per-target] [target...]
#   targets: scene_json obj stl http (default: all four); 60 s each by default.
# Each target runs on a fresh copy of its seeds (tests/fuzz/corpus/<target>) in
# build-fuzz/corpus/<target>, so nothing new is ever written into the repository; crash, leak,
# timeout and out-of-memory inputs go to build-fuzz/artifacts/<target>/, the full log to
# build-fuzz/logs/<target>.log. Prints per target: runs, seconds, corpus size, crashes and
# sanitizer reports. Exits 1 if any target crashed (or reported), 2 on a usage or build error.
# Environment: JOBS (build, default 2), FUZZ_PARALLEL (targets at once, default 1),
# RSS_LIMIT_MB (default 2048), UNIT_TIMEOUT_S (per input, default 10), SKIP_BUILD=1,
# KEEP_CORPUS=1 (go on from build-fuzz/corpus instead of the seeds).
set -euo pipefail

cd "$(dirname "$0")/.."

SECONDS_PER_TARGET="${1:-60}"
shift || true
if ! [[ "$SECONDS_PER_TARGET" =~ ^[0-9]+$ ]]; then
  echo "usage: scripts/fuzz.sh [seconds-per-target] [scene_json|obj|stl|http ...]" >&2
  exit 2
fi
ALL_TARGETS=(scene_json obj stl http)
TARGETS=("$@")
if [[ ${#TARGETS[@]} -eq 0 ]]; then TARGETS=("${ALL_TARGETS[@]}"); fi
for t in "${TARGETS[@]}"; do
  if [[ ! " ${ALL_TARGETS[*]} " =~ " ${t} " ]]; then
    echo "fuzz.sh: unknown target '${t}' (known: ${ALL_TARGETS[*]})" >&2
    exit 2
  fi
done

BUILD_DIR=build-fuzz
JOBS="${JOBS:-2}"
FUZZ_PARALLEL="${FUZZ_PARALLEL:-1}"
RSS_LIMIT_MB="${RSS_LIMIT_MB:-2048}"
UNIT_TIMEOUT_S="${UNIT_TIMEOUT_S:-10}"

# The largest input libFuzzer makes per target: the seeds' size, with room to grow.
max_len() {
  case "$1" in
    scene_json) echo 16384 ;;
    http) echo 8192 ;;
    *) echo 4096 ;;
  esac
}

if [[ "${SKIP_BUILD:-0}" != "1" ]]; then
  CC=clang CXX=clang++ nice -n 10 cmake -S . -B "$BUILD_DIR" -G Ninja \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDISMANTLE_FUZZ=ON -DDISMANTLE_BUILD_TESTS=OFF \
    -DDISMANTLE_BUILD_BENCH=OFF >/dev/null || exit 2
  fuzzers=()
  for t in "${TARGETS[@]}"; do fuzzers+=("fuzz_${t}"); done
  nice -n 10 cmake --build "$BUILD_DIR" -j"$JOBS" --target "${fuzzers[@]}" || exit 2
fi

mkdir -p "$BUILD_DIR/logs" "$BUILD_DIR/tmp"

# Runs one target; its numbers go to $BUILD_DIR/logs/<target>.summary.
run_target() {
  local t="$1"
  local corpus="$BUILD_DIR/corpus/$t"
  local artifacts="$BUILD_DIR/artifacts/$t"
  local log="$BUILD_DIR/logs/$t.log"
  if [[ "${KEEP_CORPUS:-0}" != "1" || ! -d "$corpus" ]]; then
    rm -rf "$corpus"
    mkdir -p "$corpus"
    cp tests/fuzz/corpus/"$t"/* "$corpus"/
  fi
  mkdir -p "$artifacts"
  local dict=()
  if [[ -f "tests/fuzz/dict/$t.dict" ]]; then dict=(-dict="tests/fuzz/dict/$t.dict"); fi
  local start=$SECONDS
  local rc=0
  # Undefined behaviour aborts at once (the build uses -fno-sanitize-recover); leaks are checked
  # after each input and at exit.
  TMPDIR="$PWD/$BUILD_DIR/tmp" \
    ASAN_OPTIONS="detect_leaks=1:detect_stack_use_after_return=1:strict_string_checks=1" \
    UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
    nice -n 10 "$BUILD_DIR/tests/fuzz/fuzz_$t" "$corpus" "${dict[@]}" \
    -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb="$RSS_LIMIT_MB" \
    -timeout="$UNIT_TIMEOUT_S" -max_len="$(max_len "$t")" -print_final_stats=1 \
    -artifact_prefix="$artifacts/" >"$log" 2>&1 || rc=$?
  local elapsed=$((SECONDS - start))
  local runs
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n1)
  local files bytes
  files=$(find "$corpus" -type f | wc -l)
  bytes=$(du -sb "$corpus" | cut -f1)
  local crashes
  # slow-unit-* files are kept too, but a slow input is no failure.
  crashes=$(find "$artifacts" -type f -newer "$log.start" \( -name 'crash-*' -o -name 'leak-*' \
    -o -name 'timeout-*' -o -name 'oom-*' \) 2>/dev/null | wc -l)
  local reports
  reports=$(grep -cE '^==[0-9]+==ERROR: (Address|Leak|Undefined)Sanitizer|runtime error:|ERROR: libFuzzer:' \
    "$log" || true)
  printf '%-10s runs=%-10s seconds=%-5s corpus=%s files/%s bytes crashes=%s sanitizer_reports=%s exit=%s\n' \
    "$t" "${runs:-?}" "$elapsed" "$files" "$bytes" "$crashes" "$reports" "$rc" \
    >"$BUILD_DIR/logs/$t.summary"
}

for t in "${TARGETS[@]}"; do
  touch "$BUILD_DIR/logs/$t.log.start"
  run_target "$t" &
  # At most FUZZ_PARALLEL targets at once.
  while [[ $(jobs -rp | wc -l) -ge $FUZZ_PARALLEL ]]; do wait -n || true; done
done
wait

failed=0
echo "fuzz.sh: ${SECONDS_PER_TARGET} s per target (logs and artifacts in $BUILD_DIR/)"
for t in "${TARGETS[@]}"; do
  cat "$BUILD_DIR/logs/$t.summary"
  if ! grep -q 'crashes=0 sanitizer_reports=0 exit=0$' "$BUILD_DIR/logs/$t.summary"; then
    failed=1
    echo "  see $BUILD_DIR/logs/$t.log and $BUILD_DIR/artifacts/$t/"
  fi
done
exit "$failed"
