#!/usr/bin/env bash
# The main job on its embedded default: installs what it needs, builds the
# Release ratebench and runs it on the bundled fixture log. Quick start
# command 1; as ratebench grows, this keeps pointing at its main job.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)"
rb=build/release/bench/ratebench
"$rb" --version
"$rb" log check --csv fixtures/logs/static-tactical.csv
