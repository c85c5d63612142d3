#!/usr/bin/env bash
# Formats every C and C++ source in place with the project's .clang-format:
# the same files the format_check test checks (cmake/CheckFormat.cmake).
set -euo pipefail
cd "$(dirname "$0")/.."
clang_format=$(command -v clang-format-14 || command -v clang-format)
cmake -DSOURCE_DIR="$PWD" -DCLANG_FORMAT="$clang_format" -DFIX=ON -P cmake/CheckFormat.cmake
