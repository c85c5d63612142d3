"""`ratebench analyze allan --format kalibr`: the imu.yaml parses, has Kalibr's keys, each with its unit
in a comment, and its values are the worst axis of each triad of the --json noise terms (N for the noise
densities, K for the random walks; an upper bound where K is not resolved, and then a comment says so).

Usage: kalibr_export_test.py RATEBENCH LOG.csv WORKDIR"""
import json
import math
import os
import random
import subprocess
import sys

try:
    import yaml
except ImportError:  # a flat key: value file; enough for this one
    yaml = None


def parse(text):
    if yaml is not None:
        return yaml.safe_load(text)
    out = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            k, v = line.split(":", 1)
            v = v.strip()
            try:
                out[k.strip()] = float(v)
            except ValueError:
                out[k.strip()] = v
    return out


def white_log(path):
    """White noise only, 200 s at 100 Hz: no rate random walk to resolve, so every K is an upper bound."""
    rng = random.Random(7)
    with open(path, "w") as f:
        f.write("t,gx,gy,gz,ax,ay,az\n")
        for i in range(20000):
            f.write("%.2f,%s\n" % (i * 0.01, ",".join("%.9g" % (s * rng.gauss(0.0, 1.0)) for s in
                                                      (1e-3, 1e-3, 1e-3, 2e-3, 2e-3, 2e-3))))


def main():
    if len(sys.argv) != 4:
        raise SystemExit(__doc__)
    rb, log, work = sys.argv[1:]
    os.makedirs(work, exist_ok=True)
    rc = run_case(rb, log)
    white = os.path.join(work, "white.csv")
    white_log(white)
    return rc or run_case(rb, white, expect_bounds=True)


def run_case(rb, log, expect_bounds=False):
    print("--- %s" % log)
    j = json.loads(subprocess.run([rb, "analyze", "allan", "--csv", log, "--json"], check=True,
                                  capture_output=True, text=True).stdout)
    text = subprocess.run([rb, "analyze", "allan", "--csv", log, "--format", "kalibr"], check=True,
                          capture_output=True, text=True).stdout
    y = parse(text)
    failures = []

    def check(ok, what):
        print("%-4s %s" % ("ok" if ok else "FAIL", what))
        if not ok:
            failures.append(what)

    units = {"accelerometer_noise_density": "m/s^2/sqrt(Hz)", "accelerometer_random_walk": "m/s^3/sqrt(Hz)",
             "gyroscope_noise_density": "rad/s/sqrt(Hz)", "gyroscope_random_walk": "rad/s^2/sqrt(Hz)",
             "update_rate": "Hz"}
    lines = {l.split(":", 1)[0]: l for l in text.splitlines() if ":" in l and not l.startswith("#")}
    for key, unit in units.items():
        check(key in y and isinstance(y[key], (int, float)), "%s present and a number" % key)
        check(key in lines and ("# " + unit) in lines[key], "%s has its unit (%s) in a comment" % (key, unit))

    terms = j["noise_terms"]

    def worst(axes, term):
        vals = []
        for a in axes:
            t = terms[a][term]
            vals.append((t["value"] if "value" in t else t["upper_bound"], "value" not in t, a))
        return max(vals)

    for prefix, axes in (("accelerometer", ("ax", "ay", "az")), ("gyroscope", ("gx", "gy", "gz"))):
        for key, term in (("noise_density", "N"), ("random_walk", "K")):
            v, bound, axis = worst(axes, term)
            name = prefix + "_" + key
            check(math.isclose(y[name], v, rel_tol=1e-5),
                  "%s = %.6e, the worst axis (%s) of the JSON's %s: %.6e" % (name, y[name], axis, term, v))
            check(("axis " + axis) in lines[name], "%s names its axis" % name)
            check(("UPPER BOUND" in lines[name]) == bound, "%s says whether it is an upper bound (%s)" % (name, bound))
            if expect_bounds and key == "random_walk":
                check(bound, "%s: white noise alone does not resolve K: an upper bound" % name)
    # The N of the JSON's `noise` key is the same number (the SI densities carry over unchanged).
    check(math.isclose(y["gyroscope_noise_density"], max(j["noise"][a]["N"] for a in ("gx", "gy", "gz")),
                       rel_tol=1e-5), "gyroscope_noise_density is the largest gyro N")
    t = j["tau_s"][0]
    check(math.isclose(y["update_rate"], 1.0 / t, rel_tol=1e-4), "update_rate %g Hz = 1 / tau0" % y["update_rate"])
    check("worst" in text and "axis" in text, "a comment says the worst axis is used")
    # --json with --format kalibr is refused.
    r = subprocess.run([rb, "analyze", "allan", "--csv", log, "--format", "kalibr", "--json"], capture_output=True,
                       text=True)
    check(r.returncode == 2, "--format kalibr --json is refused (exit %d)" % r.returncode)
    if failures:
        print("FAIL: %d check(s)" % len(failures))
        return 1
    print("kalibr export of %s: consistent with the JSON noise terms" % log)
    return 0


if __name__ == "__main__":
    sys.exit(main())
