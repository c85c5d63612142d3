#!/usr/bin/env bash
# A throwaway PostgreSQL server for the lab-store tests (Debian's postgresql
# package): initdb and pg_ctl on a fresh directory, on a free port of
# 127.0.0.1, as the unprivileged user nobody when run as root (CI runs as
# root and the server refuses root). Trust authentication on loopback only,
# plus a role `bench` with a password, for the authentication tests.
#   pg_server.sh start DIR [WATCH_PID]   start; DIR/uri holds the connection URI
#   pg_server.sh stop DIR                stop (immediate) and remove DIR
#   pg_server.sh pause DIR / resume DIR  stop and restart on the same port
# A guard process stops the server when WATCH_PID (default: the caller) ends,
# so a killed test run leaves no server behind.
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

ctl_start() {
  local port
  port=$(cat "$dir/port")
  as_owner "$bin/pg_ctl" -D "$dir/data" -l "$dir/log" -w -t 60 \
    -o "-h 127.0.0.1 -p $port -k $dir -F -c fsync=off -c full_page_writes=off -c max_connections=40" start \
    </dev/null >/dev/null
  # Ready when it takes a connection (pg_ctl -w waits for that already; this says so).
  "$bin/pg_isready" -q -h 127.0.0.1 -p "$port" -t 30
}

case "$cmd" in
start)
  watch=${3:-$PPID}
  rm -rf "$dir"
  mkdir -p "$dir"
  chmod 700 "$dir"
  [ "$(id -u)" -ne 0 ] || chown nobody:nogroup "$dir"
  as_owner "$bin/initdb" -D "$dir/data" -U postgres -A trust --no-sync -E UTF8 --locale=C >/dev/null
  # Loopback only; the role bench must give its password (scram-sha-256).
  cat >"$dir/data/pg_hba.conf" <<HBA
host all bench 127.0.0.1/32 scram-sha-256
host all all 127.0.0.1/32 trust
HBA
  for attempt in 1 2 3; do
    python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])' >"$dir/port"
    [ "$(id -u)" -ne 0 ] || chown nobody:nogroup "$dir/port"
    if ctl_start; then break; fi
    [ "$attempt" -lt 3 ] || { cat "$dir/log" >&2; exit 1; }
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
  if [ -f "$dir/data/postmaster.pid" ]; then
    as_owner "$bin/pg_ctl" -D "$dir/data" -m immediate -w stop >/dev/null 2>&1 || true
  fi
  if [ -f "$dir/guard" ]; then  # stopped by hand: the guard (its own process group) is done
    kill -- "-$(cat "$dir/guard")" 2>/dev/null || true
  fi
  rm -rf "$dir"
  ;;
pause)
  as_owner "$bin/pg_ctl" -D "$dir/data" -m immediate -w stop >/dev/null
  ;;
resume)
  ctl_start
  ;;
*)
  echo "usage: pg_server.sh start|stop|pause|resume DIR" >&2
  exit 2
  ;;
esac
