#!/usr/bin/env bash
# The main job on its embedded default (quick start command 1): installs what
# it needs, builds the Release ratebench and runs turn-on-repeatability — 10
# times [power cycle, 60 s warm-up, 180 s static, a 90 deg turn, 180 s
# static], the rotation method at each turn-on — on the simulated lab
# embedded in the process, then writes the repeatability report.
# Outputs in build/main-job/: the trial store, the HTML and Markdown reports,
# and truth.json (what the simulated lab really was: every turn-on's biases).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)"
rb=build/release/bench/ratebench
out=build/main-job
rm -rf "$out" && mkdir -p "$out"
"$rb" --version
"$rb" validate procedures/library/turn-on-repeatability.yaml --bench fixtures/benches/two-axis-lab.yaml
# Exit status 1 would mean a limit failed (a FAIL measurement): the job
# still wrote its store and report, so say so and pass the status on.
set +e
"$rb" run procedures/library/turn-on-repeatability.yaml --sim --imu SIM-0001 --db "$out/bench.sqlite" --yes \
  --report "$out/turn-on-repeatability.html" --truth-out "$out/truth.json"
rc=$?
set -e
"$rb" report repeatability --db "$out/bench.sqlite" --imu SIM-0001 --include-simulated --format md -o "$out/turn-on-repeatability.md"
"$rb" report repeatability --db "$out/bench.sqlite" --imu SIM-0001 --include-simulated --format json -o "$out/turn-on-repeatability.json"
# The report beside the truth: informative (a 95 % interval misses by chance), not the job's status.
python3 scripts/main-job-truth.py "$out/turn-on-repeatability.json" "$out/truth.json" | tee "$out/truth-check.txt" || true
echo "main job: store $out/bench.sqlite, report $out/turn-on-repeatability.html (exit $rc)"
exit $rc
