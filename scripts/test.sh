#!/usr/bin/env bash
# The test suite: installs what it needs, builds with ASan + UBSan (warnings
# are errors) and runs every test with ctest. Quick start command 2.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset asan
cmake --build --preset asan -j "$(nproc)"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --preset asan "$@"
