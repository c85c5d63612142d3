#!/usr/bin/env bash
# The register map checked with independent peers:
#  1. mbpoll (a Modbus master from Debian) reads and commands ratebench's
#     simulated table;
#  2. ratebench's driver talks to a python3-pymodbus server that serves the
#     documented map.
# Usage: modbus_peers_test.sh SIM_TABLE_SERVER TABLE_PROBE PYMODBUS_SERVER_PY WORK_DIR
set -euo pipefail
server=$1 probe=$2 pyserver=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
# Waits for a condition, polling, bounded by a generous wall-time deadline
# (a loaded machine starts python and pymodbus slowly): until SECONDS COMMAND...
until_true() {
  local deadline=$((SECONDS + $1)); shift
  until "$@"; do
    [ "$SECONDS" -lt "$deadline" ] || return 1
    sleep 0.1
  done
}
wait_for() { until_true 120 test -s "$1" || { echo "timeout waiting for $1"; exit 1; }; }

# 1. mbpoll against the simulated table (10 x speed).
"$server" "$work/sim.port" 10 & pids+=($!)
wait_for "$work/sim.port"
port=$(cat "$work/sim.port")
mb=(mbpoll -m tcp -a 1 -p "$port" -0 -1 -q)
axes=$("${mb[@]}" -t 4 -r 100 -c 1 127.0.0.1 | grep -E '^\[100\]' | awk '{print $2}')
[ "$axes" = "1" ] || { echo "mbpoll read axes '$axes', expected 1"; exit 1; }
"${mb[@]}" -t 4:float -B -r 10 127.0.0.1 90 >/dev/null     # target position
"${mb[@]}" -t 4:float -B -r 12 127.0.0.1 30 >/dev/null     # rate
"${mb[@]}" -t 4:float -B -r 14 127.0.0.1 60 >/dev/null     # acceleration
"${mb[@]}" -t 4 -r 16 127.0.0.1 1 >/dev/null               # move absolute
# The move takes about 3.5 s of simulated time: poll until in position.
in_position() {
  status=$("${mb[@]}" -t 4 -r 5 -c 1 127.0.0.1 | grep -E '^\[5\]' | awk '{print $2}')
  [ -n "$status" ] && [ $((status & 1)) -eq 1 ]
}
until_true 120 in_position || { echo "status ${status:-none}: not in position"; exit 1; }
pos=$("${mb[@]}" -t 4:float -B -r 0 -c 1 127.0.0.1 | grep -E '^\[0\]' | awk '{print $2}')
awk -v p="$pos" 'BEGIN { exit !(p > 89.99 && p < 90.01) }' || { echo "mbpoll read position $pos, expected 90"; exit 1; }
echo "mbpoll: axes=$axes position=$pos status=$status"

# 2. ratebench's driver against pymodbus.
/usr/bin/python3 "$pyserver" "$work/py.port" "$work/py.dump" > "$work/py.log" 2>&1 & pypid=$!; pids+=($pypid)
wait_for "$work/py.port"
out=$("$probe" "$(cat "$work/py.port")")
echo "$out"
grep -q "model=PYMODBUS-TABLE serial=PY0001 firmware=3.0 axes=1" <<<"$out"
grep -q "position=12.5000 rate=0.0000 homed=1 in_position=1" <<<"$out"
kill -TERM "$pypid"; wait "$pypid" || true
# The driver wrote 45 deg, 10 deg/s, 20 deg/s^2 (floats, ABCD) and then command 1.
mapfile -t r < "$work/py.dump"
[ "${r[16]}" = "1" ] || { echo "command register holds ${r[16]}, expected 1"; exit 1; }
[ "${r[10]} ${r[11]}" = "16948 0" ] || { echo "target position words ${r[10]} ${r[11]}, expected 16948 0 (45.0f)"; exit 1; }
[ "${r[12]} ${r[13]}" = "16672 0" ] || { echo "rate words ${r[12]} ${r[13]}, expected 16672 0 (10.0f)"; exit 1; }
echo "pymodbus: the driver's writes match the documented map"
