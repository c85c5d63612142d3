#!/usr/bin/env bash
# The test suite (quick start command 2): installs what it needs, builds with
# ASan + UBSan (warnings are errors, asserts on, the benchmarks compiled but
# not run) and runs every test with ctest; then builds the threaded tests
# (the simulated lab, the table drivers, the runner) with ThreadSanitizer and
# runs them again.
#   scripts/test.sh                 everything
#   scripts/test.sh CTEST_ARGS...   the ASan build only, ctest given the args
#                                   (e.g. -L unit, -R sim_lab)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
# ccache, where installed, shares objects between build trees and between
# clones at different paths (paths under the clone are hashed as relative).
launcher=()
if command -v ccache >/dev/null; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
fi
jobs=$(nproc)

cmake --preset asan "${launcher[@]}"
cmake --build --preset asan -j "$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --preset asan "$@"
[ "$#" -eq 0 ] || exit 0

# The tsan build compiles only the threaded tests' targets (CMakePresets.json)
# and ctest runs the tests labelled tsan.
cmake --preset tsan "${launcher[@]}"
cmake --build --preset tsan -j "$jobs"
TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 ctest --preset tsan
