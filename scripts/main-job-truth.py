#!/usr/bin/env python3
"""The main job's report beside the simulated lab's truth file.

    scripts/main-job-truth.py REPORT.json TRUTH.json

For each gyro axis: the rotation-method bias's turn-on standard deviation
over the trials (the report's `measurements.rotation.gyro_bias_*`, with its
exact 95 % chi-square interval) against what the lab simulated: the sigma of
its turn-on bias draws (`imu.gyro.turn_on_sigma_radps`), and the spread to
expect from the estimates, sqrt(turn-on sigma^2 + mean estimate sigma^2).
Also the spread of the biases the lab actually drew at these turn-ons
(`power_ups[].gyro_bias_radps`, the power-up whose `n` is the trial's `seq`),
which the estimates should follow trial by trial. Exit 1 when the expected spread lies outside the interval on an axis:
with 3 axes at 95 %, about one job in seven has one such axis by chance.
"""
import json
import math
import statistics
import sys

DEGPH = 180.0 / math.pi * 3600.0


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    report = json.load(open(sys.argv[1]))
    truth = json.load(open(sys.argv[2]))
    sigma_on = truth["imu"]["gyro"]["turn_on_sigma_radps"]
    by_n = {u["n"]: u for u in truth["power_ups"]}
    seq_of = dict(zip(report["trial_ids"], report["trial_seqs"]))
    print("turn-on repeatability of the rotation-method gyro biases, report beside truth (deg/h):")
    print(f"  {'axis':4} {'n':>3} {'measured std':>12} {'95 % interval':>19} {'simulated':>9} "
          f"{'expected':>8} {'drawn std':>9} {'max |est-drawn|/sigma':>21}")
    outside = 0
    for i, ax in enumerate("xyz"):
        m = report["measurements"].get(f"rotation.gyro_bias_{ax}")
        if m is None or m.get("std") is None:
            print(f"  {ax}: no repeatability in the report")
            outside += 1
            continue
        lo, hi = m["std_ci95"]
        sig = [s for s in m["sigmas"] if s is not None]
        est_var = statistics.fmean(s * s for s in sig) if sig else 0.0
        sim = sigma_on[i] * DEGPH
        expected = math.sqrt(sim * sim + est_var)
        # Each estimate beside its own turn-on: trial seq n is the lab's n-th power-up (one run; an
        # aborted, retried trial keeps its number and is not in the report).
        drawn = [by_n[seq_of[tid]]["gyro_bias_radps"][i] * DEGPH for tid in m["trials"]]
        drawn_std = statistics.stdev(drawn) if len(drawn) >= 2 else float("nan")
        worst = max((abs(v - d) / s for v, d, s in zip(m["values"], drawn, m["sigmas"]) if s), default=float("nan"))
        inside = lo <= expected <= hi
        outside += not inside
        print(f"  {ax:4} {m['n']:3d} {m['std']:12.4f} {lo:9.4f} .. {hi:7.4f} {sim:9.4f} {expected:8.4f} "
              f"{drawn_std:9.4f} {worst:21.2f}  {'inside' if inside else 'OUTSIDE'}")
    return 1 if outside else 0


if __name__ == "__main__":
    sys.exit(main())
