#!/usr/bin/env bash
# The suite as it must pass anywhere: a clean clone of this repository's
# HEAD at a path longer than 100 characters with a space in it, one busy
# process per core beside it, and `bash .ci/run` there.
#   scripts/stress-test.sh [PARENT_DIR]      (default: /tmp)
# Prints the wall time and exits with .ci/run's status. The clone is removed
# afterwards unless KEEP=1.
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
parent=${1:-/tmp}
dir="$parent/ratebench stress $(date +%Y%m%d-%H%M%S)/a deliberately long folder name to pass one hundred characters/clone"
mkdir -p "$(dirname "$dir")"
git clone -q --no-hardlinks "$src" "$dir"
echo "stress: clone at '$dir' (${#dir} characters), $(nproc) busy processes beside it"

hogs=()
stop_hogs() {
  for p in "${hogs[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${hogs[@]}"; do wait "$p" 2>/dev/null || true; done
  hogs=()
}
cleanup() {
  stop_hogs
  [ "${KEEP:-0}" = 1 ] || rm -rf "$(dirname "$(dirname "$dir")")"
}
trap cleanup EXIT
for _ in $(seq "$(nproc)"); do
  bash -c 'while :; do :; done' &
  hogs+=($!)
done

start=$SECONDS
set +e
(cd "$dir" && bash .ci/run)
rc=$?
set -e
echo "stress: .ci/run exited $rc after $((SECONDS - start)) s"
exit $rc
