#!/usr/bin/env bash
# Formats every C++ source in place with the project's .clang-format.
set -euo pipefail
cd "$(dirname "$0")/.."
find core log estimation drivers db procedures bench tests benchmarks -name '*.h' -o -name '*.cc' |
  grep -v '^tests/data/' | xargs clang-format -i
