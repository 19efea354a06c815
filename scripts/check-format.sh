#!/usr/bin/env bash
# Checks that every C++ file under core api db server tests bench matches .clang-format.
# Read-only: it never rewrites a file. Exits 1 and lists the offending files, 0 when all are clean.
# To fix one file: clang-format -i path/to/file.cc
set -euo pipefail

cd "$(dirname "$0")/.."

CLANG_FORMAT="${CLANG_FORMAT:-}"
if [[ -z "$CLANG_FORMAT" ]]; then
  for candidate in clang-format clang-format-14; do
    if command -v "$candidate" >/dev/null 2>&1; then
      CLANG_FORMAT="$candidate"
      break
    fi
  done
fi
if [[ -z "$CLANG_FORMAT" ]]; then
  echo "check-format: clang-format not found (scripts/install-deps.sh installs it)" >&2
  exit 2
fi

# Build trees (build/, build-*/) may hold generated sources; they are not ours to format.
mapfile -d '' files < <(
  find core api db server tests bench \
    -type d \( -name 'build' -o -name 'build-*' -o -name '_deps' \) -prune -o \
    -type f \( -name '*.h' -o -name '*.cc' \) -print0 2>/dev/null | sort -z)

if [[ ${#files[@]} -eq 0 ]]; then
  echo "check-format: no C++ files found" >&2
  exit 2
fi

bad=()
for f in "${files[@]}"; do
  if ! "$CLANG_FORMAT" --dry-run --Werror "$f" >/dev/null 2>&1; then
    bad+=("$f")
  fi
done

if [[ ${#bad[@]} -gt 0 ]]; then
  echo "check-format: ${#bad[@]} of ${#files[@]} files need clang-format ($("$CLANG_FORMAT" --version | head -n1)):"
  printf '  %s\n' "${bad[@]}"
  echo "fix with: $CLANG_FORMAT -i <file>"
  exit 1
fi
echo "check-format: ${#files[@]} files clean"
