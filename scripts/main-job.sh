#!/usr/bin/env bash
# The main job on its embedded default: installs what it needs, builds the
# Release ratebench and runs what it can do today on the bundled simulated
# logs: fine alignment (the paper's 15-state filter) and the paper's rotation
# method. Quick start command 1; as ratebench grows (procedures, the
# simulated lab), this keeps pointing at its main job.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)"
rb=build/release/bench/ratebench
"$rb" --version
"$rb" log check --csv fixtures/logs/static-tactical.csv
"$rb" analyze align --csv fixtures/logs/static-tactical.csv
"$rb" analyze rotation --csv fixtures/logs/rotation-tactical.csv
