#!/bin/sh
# Installs every Debian package Dismantle needs to build, test and run.
# Idempotent: packages already present are skipped by apt-get. Works on a minimal
# Debian 12 (no compiler, cmake or git yet). Run as root or with sudo available.
# DISMANTLE_WITH_NODE=1 adds Node.js and npm, DISMANTLE_WITH_BROWSER=1 Chromium as well.
set -eu

PACKAGES="
  ca-certificates git build-essential cmake ninja-build pkg-config
  clang-format
  libsimbody-dev libeigen3-dev libfcl-dev libccd-dev libompl-dev
  libboost-serialization-dev libboost-filesystem-dev libboost-system-dev
  libcpp-httplib-dev nlohmann-json3-dev libsqlite3-dev sqlite3 libssl-dev
  libpq-dev
  libexpected-dev libspdlog-dev libfmt-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libqhull-dev libbullet-extras-dev libbullet-dev
  coinor-libclp-dev
  curl jq
"
# PostgreSQL's server: the tests and scripts/cluster.sh start a throwaway one. An image that only
# runs `dismantle` (client of a PostgreSQL elsewhere) skips it: DISMANTLE_WITHOUT_PG_SERVER=1.
if [ "${DISMANTLE_WITHOUT_PG_SERVER:-0}" != "1" ]; then
  PACKAGES="$PACKAGES postgresql-15"
fi
if [ "${DISMANTLE_WITH_BROWSER:-0}" = "1" ]; then
  PACKAGES="$PACKAGES chromium"
fi
# Node.js and npm: DISMANTLE_WITH_NODE=1 (CI: `npm ci` and scripts/lint-openapi.sh), and for the
# browser tests. A node or npm already on PATH is kept, whatever package brought it: a Node.js
# from another source than Debian has a nodejs package that bundles npm and conflicts with
# Debian's npm package, so asking apt for "npm" there would fail.
if [ "${DISMANTLE_WITH_NODE:-0}" = "1" ] || [ "${DISMANTLE_WITH_BROWSER:-0}" = "1" ]; then
  command -v node >/dev/null 2>&1 || PACKAGES="$PACKAGES nodejs"
  command -v npm >/dev/null 2>&1 || PACKAGES="$PACKAGES npm"
fi

SUDO=""
if [ "$(id -u)" != "0" ]; then SUDO="sudo"; fi

missing=""
for p in $PACKAGES; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing="$missing $p"
  fi
done

if [ -z "$missing" ]; then
  echo "install-deps: all packages present"
  exit 0
fi

echo "install-deps: installing$missing"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# shellcheck disable=SC2086
$SUDO apt-get install -y -qq --no-install-recommends $missing
