#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan + libFuzzer) and runs
# each for a bounded time: scripts/fuzz.sh [SECONDS_PER_TARGET] [WORK_DIR]
# The test suite runs it (ctest: fuzz_decoders) for 15 s per target.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-15}
work=${2:-build/fuzz}
mkdir -p "$work"
flags=(-std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
       -Icore/include -Ilog/include -Idrivers/include -I/usr/include/eigen3)
clang++ "${flags[@]}" tests/fuzz/fuzz_imu_frames.cc drivers/src/imu_frames.cc -o "$work/fuzz_imu_frames"
clang++ "${flags[@]}" tests/fuzz/fuzz_csv_log.cc log/src/csv_log.cc -o "$work/fuzz_csv_log"
clang++ "${flags[@]}" tests/fuzz/fuzz_level_lines.cc drivers/src/level_protocols.cc -o "$work/fuzz_level_lines"
for target in fuzz_imu_frames fuzz_csv_log fuzz_level_lines; do
  mkdir -p "$work/corpus_$target"
  "$work/$target" -max_total_time="$seconds" -rss_limit_mb=2048 -print_final_stats=1 \
    "$work/corpus_$target" 2>&1 | tail -n 12
done
echo "fuzz: every target ran ${seconds} s without a finding"
