#!/bin/sh
# A cluster on this machine, to see how Dismantle spreads over several: a PostgreSQL in a
# temporary folder (scripts/pg-test-server.sh), two API servers that run no jobs
# (`serve --workers 0`) and three workers (`dismantle worker`), all on that database. Posts a
# scene and a plan (experiment 1, no optimizations: about 500 checks) to the first server,
# watches the plan's events from the second, prints the result and the task counters per
# worker from /metrics, and stops everything (also on Ctrl-C or an error).
#   scripts/cluster.sh [--keep]     --keep: leave it running until Enter is pressed
# Needs a build (scripts/build.sh or cmake; DISMANTLE_BUILD names another build folder), curl
# and jq (scripts/install-deps.sh installs them and PostgreSQL).
set -eu

cd "$(dirname "$0")/.."
keep=0
[ "${1:-}" = "--keep" ] && keep=1
bin=${DISMANTLE_BUILD:-build}/dismantle
if [ ! -x "$bin" ]; then
  echo "cluster: $bin not found; build first: cmake -S . -B build -G Ninja && cmake --build build --target dismantle" >&2
  exit 2
fi

work=$(mktemp -d /tmp/dismantle-cluster.XXXXXX)
pids=""
cleanup() {
  for p in $pids; do kill "$p" 2>/dev/null || true; done
  for p in $pids; do wait "$p" 2>/dev/null || true; done
  scripts/pg-test-server.sh stop "$work/pg" >/dev/null 2>&1 || true
  rm -rf "$work"
}
trap cleanup EXIT INT TERM

url=$(scripts/pg-test-server.sh start "$work/pg")
echo "cluster: PostgreSQL at $url"

# serve NAME: starts an API server on a free port (in this shell, so that cleanup stops it).
serve() {
  "$bin" serve --port 0 --db "$url" --workers 0 --log-level warn >"$work/$1.out" 2>"$work/$1.err" &
  pids="$pids $!"
}
# port NAME: waits for server NAME's port and prints it.
port() {
  for _ in $(seq 1 200); do
    p=$(sed -n 's|.*serving on http://[^:]*:\([0-9]*\)/.*|\1|p' "$work/$1.out")
    if [ -n "$p" ]; then echo "$p"; return 0; fi
    sleep 0.05
  done
  cat "$work/$1.err" >&2
  return 1
}
serve a
serve b
a=$(port a)
b=$(port b)
echo "cluster: API servers on http://127.0.0.1:$a/ and http://127.0.0.1:$b/ (they run no jobs)"
for w in 1 2 3; do
  "$bin" worker --db "$url" --threads 1 --log-level warn >"$work/w$w.out" 2>"$work/w$w.err" &
  pids="$pids $!"
done
for w in 1 2 3; do
  for _ in $(seq 1 200); do grep -q running "$work/w$w.out" && break; sleep 0.05; done
  sed 's/^dismantle /cluster: /' "$work/w$w.out"
done

scene=$(curl -sf -X POST "http://127.0.0.1:$a/v1/scenes" -H 'Content-Type: application/json' \
  --data-binary @examples/experiment1.json | jq -r .id)
job=$(curl -sf -X POST "http://127.0.0.1:$a/v1/scenes/$scene/plans" \
  -H 'Content-Type: application/json' -d '{"optimizations": "none"}' | jq -r .id)
echo "cluster: plan $job posted to server A; watching its events on server B"
curl -sN --max-time 600 "http://127.0.0.1:$b/v1/jobs/$job/events" | {
  event=""
  while IFS= read -r line; do
    case "$line" in
      "event: done") echo "cluster: B saw the plan end"; break ;;
      "event: "*) event=${line#event: } ;;
      data:*) [ "$event" = "progress" ] && echo "cluster: B progress ${line#data: }" ;;
    esac
  done
}
curl -sf "http://127.0.0.1:$b/v1/jobs/$job" |
  jq -c '{state, attempts, checks: .summary.attempts, stable: .summary.stable_configurations, wall_seconds: .summary.wall_seconds}' |
  sed 's/^/cluster: result /'
state=$(curl -sf "http://127.0.0.1:$b/v1/jobs/$job" | jq -r .state)
echo "cluster: tasks per worker (GET /metrics on server A):"
curl -sf "http://127.0.0.1:$a/metrics" | grep -E '^dismantle_(tasks|worker_)' | sed 's/^/  /'
if [ "$keep" = "1" ]; then
  echo "cluster: running; press Enter to stop"
  read -r _
fi
[ "$state" = "succeeded" ]
