#!/bin/sh
# Installs the npm packages pinned in package-lock.json: three and cytoscape, which the server
# serves to the viewer, and the tools of the tests (playwright-core, Redocly CLI). Skipped when
# node_modules was installed from this same lock file. Needs node and npm (install-deps.sh with
# DISMANTLE_WITH_NODE=1 brings them).
set -eu

cd "$(dirname "$0")/.."

stamp=node_modules/.dismantle-package-lock.json
if [ -f "$stamp" ] && cmp -s package-lock.json "$stamp"; then
  echo "npm-deps: node_modules matches package-lock.json"
  exit 0
fi
npm ci --no-audit --no-fund
cp package-lock.json "$stamp"
