#!/usr/bin/env bash
# Builds the libFuzzer targets (the fuzz preset: clang, ASan + UBSan +
# libFuzzer; CMake targets in tests/fuzz) and runs each for a bounded time:
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [CORPUS_DIR]
# The test suite runs it (ctest: fuzz_decoders) for 15 s per target.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-15}
work=${2:-build/fuzz/corpus}
launcher=()
if command -v ccache >/dev/null; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
fi
[ -f build/fuzz/CMakeCache.txt ] || cmake --preset fuzz "${launcher[@]}" >/dev/null
cmake --build --preset fuzz -j "$(nproc)"
mkdir -p "$work"
for target in fuzz_imu_frames fuzz_csv_log fuzz_level_lines; do
  mkdir -p "$work/$target"
  if ! build/fuzz/tests/fuzz/"$target" -max_total_time="$seconds" -rss_limit_mb=2048 -print_final_stats=1 \
    "$work/$target" >"$work/$target.log" 2>&1; then
    tail -n 60 "$work/$target.log"
    echo "fuzz: $target found a failure"
    exit 1
  fi
  tail -n 12 "$work/$target.log"
done
echo "fuzz: every target ran ${seconds} s without a finding"
