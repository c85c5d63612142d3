#!/usr/bin/env bash
# "A server that is down never slows the run", measured: the wall-clock time
# of `ratebench run` on the simulated lab without --sync-to, and with
# --sync-to a lab store that
#   refused: nothing listens on the port (connection refused at once)
#   hung:    a port that takes connections and never answers (a hung server,
#            or a firewall that lets the handshake through), where libpq
#            would wait its connect timeout (10 s)
# each REPEATS times (default 5), interleaved. Prints one line per run and
# the median of each. No server is needed.
#   benchmarks/run_sync_down.sh [RATEBENCH_BINARY] [REPEATS]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${1:-$here/build/release/bench/ratebench}
repeats=${2:-5}
procedure=$here/procedures/library/rotation-bias.yaml
work=$(mktemp -d)
silent_pid=""
cleanup() {
  [ -z "$silent_pid" ] || kill "$silent_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
# The hung server: accepts, holds the connections, never writes a byte.
python3 -c '
import socket, sys
s = socket.socket(); s.bind(("127.0.0.1", 0)); s.listen(64)
print(s.getsockname()[1], flush=True)
held = []
while True: held.append(s.accept()[0])
' >"$work/port" &
silent_pid=$!
for _ in $(seq 50); do [ -s "$work/port" ] && break; sleep 0.1; done
hung_port=$(cat "$work/port")

one() {  # NAME [--sync-to URI]: one run's wall-clock seconds, and its sync summary
  local name=$1
  shift
  rm -f "$work"/bench.sqlite*
  local t0 t1
  t0=$(date +%s.%N)
  "$bin" run "$procedure" --sim --imu SIM-S --db "$work/bench.sqlite" --yes --set warmup=2s --set static=30s \
    --speed 50 --json "$@" >"$work/out" 2>&1
  t1=$(date +%s.%N)
  local sync
  sync=$(grep -o '"sync":{[^}]*}' "$work/out" | head -1 || true)
  printf '%-8s %6.2f s  %s\n' "$name" "$(echo "$t1 - $t0" | bc)" "${sync:0:160}" | tee -a "$work/times"
}

echo "load: $(uptime | sed 's/.*load average: //')"
for _ in $(seq "$repeats"); do
  one none
  one refused --sync-to "postgresql://postgres@127.0.0.1:1/lab"
  one hung --sync-to "postgresql://postgres@127.0.0.1:$hung_port/lab"
done
echo "load: $(uptime | sed 's/.*load average: //')"
for name in none refused hung; do
  median=$(awk -v n="$name" '$1 == n {print $2}' "$work/times" | sort -n | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
  echo "median $name: $median s"
done
