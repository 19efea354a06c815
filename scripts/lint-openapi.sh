#!/usr/bin/env bash
# Lints the HTTP contract api/openapi.json with Redocly CLI (the version pinned in package.json,
# installed by `npm ci`; nothing is downloaded here). Rules: .redocly.yaml (the recommended set).
# Fails on any error; warnings are printed and also fail unless LINT_ALLOW_WARNINGS=1.
set -euo pipefail

cd "$(dirname "$0")/.."

if [[ ! -x node_modules/.bin/redocly ]]; then
  echo "lint-openapi: node_modules/.bin/redocly is missing; run 'npm ci' first" >&2
  exit 1
fi

# api/openapi.json must be plain JSON (the server serves it as it is).
node -e 'JSON.parse(require("fs").readFileSync("api/openapi.json", "utf8"))'

out=$(mktemp)
trap 'rm -f "$out"' EXIT
rc=0
npx --no-install redocly lint --config .redocly.yaml api/openapi.json 2>&1 | tee "$out" || rc=$?
if [[ $rc -ne 0 ]]; then
  echo "lint-openapi: errors (exit $rc)" >&2
  exit "$rc"
fi
if grep -qE '^You have [0-9]+ warnings?\.' "$out" && [[ "${LINT_ALLOW_WARNINGS:-0}" != "1" ]]; then
  echo "lint-openapi: warnings (set LINT_ALLOW_WARNINGS=1 to accept them)" >&2
  exit 1
fi
echo "lint-openapi: ok"
