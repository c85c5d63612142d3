"""`ratebench analyze gm` per channel: a log with Gauss-Markov drift on gx and white noise alone on the
other channels. gx keeps its tau and sigma; a white channel says identified: false with the reason;
--channels limits the analysis; every run exits 0 (exit 2 only for unusable input).

The log is drawn here, with its own generator (no ratebench code): gx is an AR(1) Gauss-Markov process,
x_{k+1} = exp(-dt/tau) x_k + sigma sqrt(1 - exp(-2 dt/tau)) w_k, plus white noise 5 times sigma;
T = 200 tau at 2 Hz (where the stated sigmas are checked by Monte Carlo in gauss_markov_test).

Usage: gauss_markov_cli_test.py RATEBENCH WORKDIR"""
import json
import math
import os
import random
import subprocess
import sys

TAU_S, SIGMA, WHITE, FS, RECORD_S = 100.0, 1e-5, 5e-5, 2.0, 20000.0


def write_log(path):
    rng = random.Random(1313)
    dt = 1.0 / FS
    phi = math.exp(-dt / TAU_S)
    q = SIGMA * math.sqrt(1.0 - phi * phi)
    x = SIGMA * rng.gauss(0.0, 1.0)
    with open(path, "w") as f:
        f.write("t,gx,gy,gz,ax,ay,az\n")
        for i in range(int(RECORD_S * FS)):
            x = phi * x + q * rng.gauss(0.0, 1.0)
            row = [x + WHITE * rng.gauss(0.0, 1.0)] + [WHITE * rng.gauss(0.0, 1.0) for _ in range(2)]
            row += [1e-3 * rng.gauss(0.0, 1.0), 1e-3 * rng.gauss(0.0, 1.0), -9.81 + 1e-3 * rng.gauss(0.0, 1.0)]
            f.write("%.1f,%s\n" % (i * dt, ",".join("%.9g" % v for v in row)))


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    rb, work = sys.argv[1:]
    os.makedirs(work, exist_ok=True)
    log = os.path.join(work, "gm-one-axis.csv")
    write_log(log)
    failures, passed = [], []

    def check(ok, what):
        print("%-4s %s" % ("ok" if ok else "FAIL", what))
        (passed if ok else failures).append(what)

    def run(*args):
        p = subprocess.run([rb, "analyze", "gm", "--csv", log] + list(args), capture_output=True, text=True)
        return p.returncode, p.stdout, p.stderr

    rc, out, err = run("--channels", "gx,gy", "--json")
    check(rc == 0, "--channels gx,gy exits 0 (got %d: %s)" % (rc, err.strip()))
    j = json.loads(out) if rc == 0 else {}
    check(sorted(j) == ["gx", "gy"], "--channels gx,gy reports gx and gy only (got %s)" % sorted(j))
    gx, gy = j.get("gx", {}), j.get("gy", {})
    check(gx.get("identified") is True, "gx (drift) identified: %s" % gx.get("reason", ""))
    if gx.get("identified"):
        tau, tau_sd = gx["tau_s"], gx["tau_sigma_s"]
        sig, sig_sd = gx["sigma"], gx["sigma_sigma"]
        print("     gx tau %.1f +- %.1f s (truth %g), sigma %.3g +- %.2g (truth %g), z %.1f" %
              (tau, tau_sd, TAU_S, sig, sig_sd, SIGMA, gx["correlation_z"]))
        # The fit's covariance is of log tau and log sigma (tau_sigma_s = tau sd(log tau)): 3 sd there.
        check(tau_sd > 0 and abs(math.log(tau / TAU_S)) < 3 * tau_sd / tau, "gx tau within 3 stated sigma")
        check(sig_sd > 0 and abs(math.log(sig / SIGMA)) < 3 * sig_sd / sig, "gx sigma within 3 stated sigma")
    check(gy.get("identified") is False, "gy (white noise) not identified")
    check("white noise" in gy.get("reason", ""), "gy says why: %s" % gy.get("reason", ""))
    check("tau_s" in gy and gy["tau_s"] is None and gy.get("sigma", 0) is None, "gy tau and sigma null")

    rc, out, err = run("--channels", "gy")
    check(rc == 0 and "gy" in out and "not identified" in out and "gx" not in out,
          "text, --channels gy: gy not identified, no gx, exit 0 (got %d)" % rc)

    rc, out, err = run("--json")
    j = json.loads(out) if rc == 0 else {}
    check(rc == 0 and sorted(j) == sorted(["gx", "gy", "gz", "ax", "ay", "az"]),
          "every channel reported without --channels, exit 0 (got %d, %s)" % (rc, sorted(j)))
    check(j.get("gx", {}).get("identified") is True, "gx still identified beside the white channels")

    rc, out, err = run("--channels", "gq")
    check(rc == 2 and "gq" in err, "--channels gq: exit 2, names it (got %d: %s)" % (rc, err.strip()))

    print("checks: %d passed, %d failed" % (len(passed), len(failures)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
