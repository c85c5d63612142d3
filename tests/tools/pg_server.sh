#!/usr/bin/env bash
# A throwaway PostgreSQL server for the lab-store tests (Debian's postgresql
# package): initdb and pg_ctl on a fresh directory, on a free port of
# 127.0.0.1, as the unprivileged user nobody when run as root (CI runs as
# root and the server refuses root). Trust authentication on loopback only,
# plus a role `bench` with a password, for the authentication tests.
#   pg_server.sh start DIR [WATCH_PID]   start; DIR/uri holds the connection URI
#   pg_server.sh stop DIR                stop (immediate) and remove DIR
#   pg_server.sh pause DIR / resume DIR  stop and restart on the same port
# Tests need no durability (fsync off); PG_SERVER_DURABLE=1 keeps the
# server's defaults, for benchmark figures.
# A guard process stops the server when WATCH_PID (default: the caller) ends,
# so a killed test run leaves no server behind. The server's own files live
# in a directory of its own under /tmp (DIR/run names it), which nobody can
# reach wherever the build tree is (CI checks out under /root).
set -euo pipefail
cmd=$1
dir=$2
bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
[ -x "$bin/pg_ctl" ] || { echo "pg_server: no PostgreSQL server (apt-get install postgresql)" >&2; exit 1; }

as_owner() {
  if [ "$(id -u)" -eq 0 ]; then
    setpriv --reuid=nobody --regid=nogroup --clear-groups -- "$@"
  else
    "$@"
  fi
}

fast="-F -c fsync=off -c full_page_writes=off"
[ "${PG_SERVER_DURABLE:-0}" = 0 ] || fast=""

ctl_start() {
  local port run
  port=$(cat "$dir/port")
  run=$(cat "$dir/run")
  as_owner "$bin/pg_ctl" -D "$run/data" -l "$run/log" -w -t 60 \
    -o "-h 127.0.0.1 -p $port -k $run $fast -c max_connections=40" start \
    </dev/null >/dev/null
  # Ready when it takes a connection (pg_ctl -w waits for that already; this says so).
  "$bin/pg_isready" -q -h 127.0.0.1 -p "$port" -t 30
}

case "$cmd" in
start)
  watch=${3:-$PPID}
  "$0" stop "$dir"
  mkdir -p "$dir"
  run=$(mktemp -d /tmp/ratebench-pg.XXXXXX)
  echo "$run" >"$dir/run"
  [ "$(id -u)" -ne 0 ] || chown nobody:nogroup "$run"
  as_owner "$bin/initdb" -D "$run/data" -U postgres -A trust --no-sync -E UTF8 --locale=C >/dev/null
  # Loopback only; the role bench must give its password (scram-sha-256).
  as_owner tee "$run/data/pg_hba.conf" >/dev/null <<HBA
host all bench 127.0.0.1/32 scram-sha-256
host all all 127.0.0.1/32 trust
HBA
  for attempt in 1 2 3; do
    python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])' >"$dir/port"
    if ctl_start; then break; fi
    [ "$attempt" -lt 3 ] || { cat "$run/log" >&2; exit 1; }
  done
  port=$(cat "$dir/port")
  psql -q -X -h 127.0.0.1 -p "$port" -U postgres -d postgres \
    -c "CREATE ROLE bench LOGIN PASSWORD 'hunter2-secret'" >/dev/null
  echo "postgresql://postgres@127.0.0.1:$port/postgres" >"$dir/uri"
  # The guard: waits for the watched process to end, then stops the server.
  setsid bash -c "tail --pid=$watch -f /dev/null; rm -f '$dir/guard'; '$0' stop '$dir'" </dev/null >/dev/null 2>&1 &
  echo $! >"$dir/guard"
  ;;
stop)
  [ -d "$dir" ] || exit 0
  run=$(cat "$dir/run" 2>/dev/null || true)
  if [ -n "$run" ] && [ -f "$run/data/postmaster.pid" ]; then
    as_owner "$bin/pg_ctl" -D "$run/data" -m immediate -w stop >/dev/null 2>&1 || true
  fi
  [ -z "$run" ] || rm -rf "$run"
  if [ -f "$dir/guard" ]; then  # stopped by hand: the guard (its own process group) is done
    kill -- "-$(cat "$dir/guard")" 2>/dev/null || true
  fi
  rm -rf "$dir"
  ;;
pause)
  as_owner "$bin/pg_ctl" -D "$(cat "$dir/run")/data" -m immediate -w stop >/dev/null
  ;;
resume)
  ctl_start
  ;;
*)
  echo "usage: pg_server.sh start|stop|pause|resume DIR" >&2
  exit 2
  ;;
esac
