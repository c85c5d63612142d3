#!/bin/bash
# `ratebench sim` and the inspection commands, as a technician uses them:
# start the lab, point every command at the bench file it writes, stop it.
# Usage: sim_cli_test.sh RATEBENCH WORKDIR SOURCE_DIR
set -u
RB=$1
WORK=$2
SRC=$3
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK" || exit 1
fail() { echo "FAIL: $*"; kill "$SIM" 2>/dev/null; exit 1; }
expect_rc() {  # expect_rc RC COMMAND...
  local want=$1; shift
  "$@" >out.txt 2>err.txt
  local rc=$?
  [ "$rc" = "$want" ] || { cat out.txt err.txt; fail "exit $rc, wanted $want: $*"; }
}

"$RB" sim --bench-out bad.yaml --faults imu.teleport@3s >/dev/null 2>err.txt
[ $? = 2 ] && grep -q "unknown fault" err.txt || fail "a bad --faults spec is not exit 2"

# The scenario's options are checked before anything serves (exit 2, the option named).
for bad in "--heading 400" "--heading nan" "--latitude -91" "--latitude nan" "--grade consumer" \
  "--truth-out /nonexistent/t.json"; do
  # shellcheck disable=SC2086
  "$RB" sim --bench-out bad.yaml $bad >/dev/null 2>err.txt
  [ $? = 2 ] || fail "sim $bad is not exit 2"
  grep -Eq -- "${bad%% *}|truth file" err.txt || fail "sim $bad: message without the option: $(cat err.txt)"
  [ ! -f bad.yaml ] || fail "sim $bad served anyway"
done
"$RB" run "$SRC/procedures/library/rotation-bias.yaml" --bench x.yaml --imu X --heading 10 >/dev/null 2>err.txt
[ $? = 2 ] && grep -q "add --sim" err.txt || fail "run --heading without --sim: $(cat err.txt)"

"$RB" sim --bench-out bench.yaml --speed 20 --seed 7 --truth-out "truth file.json" --heading 12.5 --imu-serial SIM-B &
SIM=$!
# Polls for the bench file, bounded by a generous wall-time deadline.
deadline=$((SECONDS + 120))
until [ -f bench.yaml ] || [ "$SECONDS" -ge "$deadline" ]; do sleep 0.1; done
[ -f bench.yaml ] || fail "no bench file"
grep -q "127.0.0.1" bench.yaml || fail "bench file does not point at loopback"
# The simulated unit's noise figures, as a data sheet states them (tactical grade by default).
grep -q "gyro_noise: {arw: 0.05 deg/sqrt(h), gm_sigma: 0.05 deg/h, gm_tau: 750 s}" bench.yaml ||
  fail "bench file without the gyros' noise figures: $(cat bench.yaml)"
grep -q "accel_noise: {gm_sigma: 20 ug, gm_tau: 300 s}" bench.yaml ||
  fail "bench file without the accelerometers' drift figures: $(cat bench.yaml)"
# A figure in the wrong unit is exit 2 naming file, line, column and field, before anything connects.
sed 's#gm_sigma: 20 ug#gm_sigma: 20 deg/h#' bench.yaml >badnoise.yaml
expect_rc 2 "$RB" table status --bench badnoise.yaml
grep -Eq 'badnoise\.yaml:[0-9]+:[0-9]+: unit "deg/h" is not a unit of an accelerometer bias.*\(in "gm_sigma"\)' err.txt ||
  fail "bad accel_noise: $(cat err.txt)"

expect_rc 0 "$RB" table status --bench bench.yaml --json
grep -q '"model":"RB-SIM-1291"' out.txt || fail "status: $(cat out.txt)"
expect_rc 0 "$RB" table home --bench bench.yaml --axis 1
expect_rc 0 "$RB" table move --bench bench.yaml --axis 1 --to 90 --rate 30 --accel 30 --json
grep -q '"in_position":true' out.txt || fail "move did not end in position: $(cat out.txt)"
grep -Eq '"position_deg":(89\.99|90)' out.txt || fail "move did not reach 90 deg: $(cat out.txt)"
expect_rc 0 "$RB" table move --bench bench.yaml --axis 1 --by -45 --rate 30 --accel 30
expect_rc 0 "$RB" table rate --bench bench.yaml --axis 1 --rate 10 --accel 20 --for 3 --json
grep -q '"moving":false' out.txt || fail "rate did not stop the table: $(cat out.txt)"
# Outside the bench's limits: refused before anything moves (exit 2).
expect_rc 2 "$RB" table move --bench bench.yaml --axis 1 --to 10 --rate 500 --accel 30
grep -q "refused" err.txt || fail "limit message: $(cat err.txt)"
# (the tilt axis has a slip ring, no travel limit: its rate limit, 60 deg/s)
expect_rc 2 "$RB" table move --bench bench.yaml --axis 2 --to 300 --rate 100 --accel 10
expect_rc 2 "$RB" table move --bench bench.yaml --axis 4 --to 1
# Values are bounded before they reach the wire.
expect_rc 2 "$RB" table move --bench bench.yaml --axis 1 --by inf --rate 10 --accel 10
grep -q "refused" err.txt || fail "an infinite move: $(cat err.txt)"
expect_rc 2 "$RB" table move --bench bench.yaml --axis 1 --to 1e39 --rate 10 --accel 10
expect_rc 2 "$RB" table rate --bench bench.yaml --axis 1 --rate 10 --for -1
expect_rc 0 "$RB" table stop --bench bench.yaml

expect_rc 0 "$RB" level read --bench bench.yaml --json
grep -q '"tilt_x_deg"' out.txt || fail "level: $(cat out.txt)"
expect_rc 0 "$RB" level read --bench bench.yaml --count 3
[ "$(wc -l < out.txt)" = 3 ] || fail "level --count 3: $(cat out.txt)"

expect_rc 0 "$RB" imu stream --bench bench.yaml --seconds 5 --power-on --csv imu.csv --json
grep -q '"checksum_errors":0' out.txt || fail "imu stream: $(cat out.txt)"
grep -q '"samples":' out.txt || fail "imu stream: $(cat out.txt)"
# It powered on while we listened: the unit said who it is.
grep -q '"serial":"SIM-B","source":"device"' out.txt || fail "imu identity: $(cat out.txt)"
expect_rc 0 "$RB" log check --csv imu.csv
# The stream had frames of the first turn-on: the truth file already tells it.
grep -q '"n": 1,' "truth file.json" || fail "truth file without the power-up: $(cat "truth file.json")"
grep -q '"heading_deg": 12.5' "truth file.json" || fail "truth file without the heading"
grep -q '"complete": false' "truth file.json" || fail "truth file complete while the lab serves"
expect_rc 0 "$RB" power status --bench bench.yaml --json
grep -q '"power":"on"' out.txt || fail "power: $(cat out.txt)"
expect_rc 0 "$RB" power off --bench bench.yaml
expect_rc 3 "$RB" imu stream --bench bench.yaml --seconds 5
grep -Eq "no valid IMU frame|no IMU samples" err.txt || fail "a silent IMU: $(cat err.txt)"

# A procedure on this lab through its bench file (the runner in its own process).
expect_rc 0 "$RB" run "$SRC/procedures/library/rotation-bias.yaml" --bench bench.yaml --imu SIM-B --db run.sqlite --yes \
  --set warmup=2s --set static=60s --json
grep -q '"outcome":"complete"' out.txt || fail "run on the sim's bench file: $(cat out.txt)"
# Another unit than the run is for: a fault at its power-on, the table stopped.
expect_rc 3 "$RB" run "$SRC/procedures/library/rotation-bias.yaml" --bench bench.yaml --imu SIM-C --db run.sqlite --yes \
  --set warmup=2s --set static=60s
grep -q 'identified itself at power-on as .* serial "SIM-B"' err.txt || fail "another unit: $(cat err.txt)"

expect_rc 2 "$RB" table status --bench missing.yaml
printf 'table:\n  protocol: modbus\n  link: {transport: tcp, port: 0}\n' > broken.yaml
expect_rc 2 "$RB" table status --bench broken.yaml
grep -q "broken.yaml:3:" err.txt || fail "bench file error without line: $(cat err.txt)"

kill -TERM "$SIM"
wait "$SIM"
rc=$?
[ "$rc" = 0 ] || fail "sim exit $rc after SIGTERM"
[ ! -f bench.yaml ] || fail "the bench file outlived the lab"
grep -q '"complete": true' "truth file.json" || fail "the truth file is not complete after the lab stopped"
echo "sim and inspection commands: ok"
