#!/bin/bash
# Every standard procedure (procedures/library/) validated against a bench
# file and run on the embedded simulated lab through the real drivers, with
# shortened times; each must end with the exit status its outcome implies.
# Usage: standard_procedures_test.sh RATEBENCH SOURCE_DIR WORKDIR
set -u
RB=$1
SRC=$2
WORK=$3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK" || exit 1
LIB=$SRC/procedures/library
BENCH=$SRC/fixtures/benches/two-axis-lab.yaml
fail() { echo "FAIL: $*"; exit 1; }

for p in "$LIB"/*.yaml; do
  "$RB" validate "$p" --bench "$BENCH" > plan.txt || fail "validate $(basename "$p")"
  grep -q "estimated duration" plan.txt || fail "no duration for $(basename "$p")"
done

run() {  # run NAME EXPECTED_RC ARGS...
  local name=$1 want=$2; shift 2
  "$RB" run "$LIB/$name.yaml" --sim --speed 100 --imu SIM-$name --db "$name.sqlite" --json "$@" > "$name.json" 2> "$name.log"
  local rc=$?
  [ "$rc" = "$want" ] || { tail -20 "$name.log"; cat "$name.json"; fail "$name: exit $rc, wanted $want"; }
  echo "$name: $(cat "$name.json")"
}

# The Eq. 22 checks are noise-driven: over 12 simulated turn-ons with 180 s
# records they scattered 2.6 deg (rotation) and 5.7 deg (azimuth) rms, 3.5
# sigma inside the 20 deg marginal band. 360 s records make it 5 sigma (both).
run turn-on-repeatability 0 --yes --set trials=2 --set warmup=5s --set static=360s --set off_time=2s \
  --report tor.html
# Two turn-ons, and one more for each trial the runner retried (a frame lost
# inside an estimate's window is retried, never estimated over).
retries=$(grep -c '^retry: ' turn-on-repeatability.log)
grep -q "\"trials\":$((2 + retries))" turn-on-repeatability.json || fail "turn-on-repeatability trials ($retries retried)"
[ -s tor.html ] || fail "no repeatability report"
"$RB" report repeatability --db turn-on-repeatability.sqlite --imu SIM-turn-on-repeatability --include-simulated --format json -o tor.json
grep -q '"channels"' tor.json || fail "report from the run's store"
# The estimates head the report; each trial names its software and instruments.
python3 - tor.json <<'PY' || fail "report content: $(head -c 400 tor.json)"
import json, sys
r = json.load(open(sys.argv[1]))
m = r["measurements"]["rotation.gyro_bias_x"]
assert m["n"] == 2 and m["unit"] == "deg/h" and len(m["sigmas"]) == 2 and m["std"] > 0, m
assert set(r["labels"]) == {"before", "after"}, list(r["labels"])
p = r["trial_provenance"][0]
assert p["software_version"] and any(i["model"].startswith("RB-SIM") for i in p["instruments"]), p
assert all(r["trial_simulated"]), r["trial_simulated"]
PY
run rotation-bias 0 --yes --set warmup=5s --set static=360s  # the same checks: 5 sigma
# A MEMS unit: its gyro noise figures in the step put the drift between the
# periods into the sigmas and the chi-square test (passes at 1 %).
run rotation-bias-mems 0 --yes --set warmup=5s --grade mems
run gyrocompass 0 --yes --set trials=2 --set warmup=5s --set align=120s --set off_time=2s
# The paper's chain across two runs: the rotation step's stored biases (with
# their sigmas, and its test's verdict) hand over to analyze align.
"$RB" analyze align --db gyrocompass.sqlite --trial 1 --gyro-bias-db rotation-bias.sqlite --gyro-bias-trial 1 \
  --json > chain.json 2> chain.err || fail "align with the rotation step's biases: $(cat chain.err)"
python3 - chain.json <<'PY' || fail "align chain: $(head -c 600 chain.json)"
import json, sys
j = json.load(open(sys.argv[1]))
assert j["gyro_bias_given"] is True and "rotation-bias.sqlite trial 1" in j["gyro_bias_given_from"], j
assert all(0 < s < 1e-5 for s in j["sigma_gyro_bias_given_radps"]), j["sigma_gyro_bias_given_radps"]
PY
run leveling 0 --yes --set trials=1 --set warmup=5s --set static=10s
run six-position 0 --yes --set warmup=5s --set static=20s --set calibration="$WORK/cal.yaml"
grep -q "matrix_sigma" cal.yaml || fail "no calibration file"
run rate-test 0 --yes --set warmup=5s --set dwell=5s
run allan-static 0 --yes --set warmup=5s --set duration=300s
# The simulated lab answers the remount prompts by remounting its IMU.
run 24-position 0 --yes --set warmup=5s --set static=10s --set calibration="$WORK/cal24.yaml"
grep -q "remounted with +y up" 24-position.log || fail "24-position did not remount"
grep -q "matrix_sigma" cal24.yaml || fail "no 24-position calibration file"
# A bad procedure moves nothing: exit 2 before any instrument is touched.
printf 'procedure: bad\nroles: [table]\nsteps:\n  - move: {axis: 1, by: 10 deg, rate: 900 deg/s, accel: 1 deg/s^2}\n' > bad.yaml
"$RB" run bad.yaml --sim --imu X --db bad.sqlite > /dev/null 2> bad.err
[ $? = 2 ] || fail "a bad procedure is not exit 2"
grep -q "bad.yaml:4:5: rate 900 deg/s is above the bench's limit" bad.err || fail "bad procedure message: $(cat bad.err)"
[ ! -f bad.sqlite ] || fail "a rejected procedure opened the store"
echo "standard procedures: ok"
