#!/bin/sh
# A throwaway PostgreSQL for the tests and scripts/cluster.sh, on this machine only.
#
#   scripts/pg-test-server.sh start STATE_DIR   initdb in a new temporary folder, start on a free
#                                               port of 127.0.0.1, write STATE_DIR/url and print it
#   scripts/pg-test-server.sh stop STATE_DIR    stop it (fast shutdown) and delete its data
#   scripts/pg-test-server.sh restart STATE_DIR stop and start again on the same port and data
#
# PostgreSQL refuses to run as root: under root (CI) the server runs as `nobody`. Trust
# authentication on 127.0.0.1 only; the superuser is `dismantle`, the database `postgres`.
# fsync is off: these databases are thrown away, and a crash of the machine is not tested.
# DISMANTLE_PG_OPTIONS adds server options, e.g. to profile statements:
#   DISMANTLE_PG_OPTIONS='-c shared_preload_libraries=pg_stat_statements'
set -eu

cmd=${1:?usage: $0 start|stop|restart STATE_DIR}
state=${2:?usage: $0 start|stop|restart STATE_DIR}

bindir=""
for d in $(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V -r); do
  if [ -x "$d/initdb" ] && [ -x "$d/pg_ctl" ]; then bindir=$d; break; fi
done
if [ -z "$bindir" ]; then
  echo "pg-test-server: no PostgreSQL server found under /usr/lib/postgresql (install postgresql-15: scripts/install-deps.sh)" >&2
  exit 1
fi

as_owner() {
  if [ "$(id -u)" = "0" ]; then
    setpriv --reuid=nobody --regid=nogroup --clear-groups -- "$@"
  else
    "$@"
  fi
}

stop() {
  if [ -f "$state/datadir" ]; then
    data=$(cat "$state/datadir")
    if [ -d "$data/pgdata" ]; then
      as_owner "$bindir/pg_ctl" -D "$data/pgdata" -m fast -w stop >/dev/null 2>&1 || true
    fi
  fi
}

start_on() {  # start_on DATA PORT: 0 if the server came up
  as_owner "$bindir/pg_ctl" -D "$1/pgdata" -l "$1/log" -w -t 30 \
    -o "-p $2 -k $1 -c listen_addresses=127.0.0.1 -c max_connections=400 -c fsync=off -c shared_buffers=64MB ${DISMANTLE_PG_OPTIONS:-}" \
    start >/dev/null 2>&1
}

case "$cmd" in
  start)
    mkdir -p "$state"
    stop
    if [ -f "$state/datadir" ]; then rm -rf "$(cat "$state/datadir")"; fi
    data=$(mktemp -d /tmp/dismantle-pg.XXXXXX)
    chmod 700 "$data"
    if [ "$(id -u)" = "0" ]; then chown nobody:nogroup "$data"; fi
    echo "$data" > "$state/datadir"
    as_owner "$bindir/initdb" -D "$data/pgdata" -U dismantle --auth=trust -E UTF8 \
      --no-locale >"$state/initdb.log" 2>&1 || { cat "$state/initdb.log" >&2; exit 1; }
    tries=0
    while :; do
      port=$(( 20000 + $(od -An -N2 -tu2 /dev/urandom | tr -d ' ') % 40000 ))
      if start_on "$data" "$port"; then break; fi
      tries=$((tries + 1))
      if [ "$tries" -ge 10 ]; then
        echo "pg-test-server: PostgreSQL did not start; its log:" >&2
        cat "$data/log" >&2 || true
        exit 1
      fi
    done
    echo "$port" > "$state/port"
    echo "postgresql://dismantle@127.0.0.1:$port/postgres" > "$state/url"
    cat "$state/url"
    ;;
  stop)
    stop
    if [ -f "$state/datadir" ]; then rm -rf "$(cat "$state/datadir")"; rm -f "$state/datadir"; fi
    rm -f "$state/url" "$state/port"
    ;;
  restart)
    data=$(cat "$state/datadir")
    as_owner "$bindir/pg_ctl" -D "$data/pgdata" -m fast -w stop >/dev/null 2>&1 || true
    start_on "$data" "$(cat "$state/port")" || { cat "$data/log" >&2; exit 1; }
    ;;
  *)
    echo "usage: $0 start|stop|restart STATE_DIR" >&2
    exit 2
    ;;
esac
