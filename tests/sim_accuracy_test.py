#!/usr/bin/env python3
"""End-to-end accuracy of the standard procedures against the simulated lab's truth.

Each case runs a procedure of procedures/library/ on the embedded simulated
lab (`ratebench run PROC --sim --truth-out T ...`), reads the estimates the
run stored (SQLite: measurements joined to trials; or the calibration file it
wrote), and compares them with what the truth file says they should be. The
physics of every comparison is written here from the truth file alone
(docs/simulated-lab.md, "The truth file"), not taken from ratebench's code.

Bands come from the noise, never from a guess:
  * an estimate with a stored 1-sigma must lie within K = 4.5 of it (with the
    Gauss-Markov drift the truth file cannot give, its residual sigma, added
    in quadrature), and that sigma must not be absurdly large against what
    the model's white noise and the record length allow;
  * an estimate without a sigma is held to K times a sigma derived here from
    the model's white noise density N over the record length T (N / sqrt(T)
    for a mean) and the drift's residual.
At 4.5 sigma a Gaussian error fails once in 150 000 comparisons.

Usage: sim_accuracy_test.py CASE RATEBENCH SOURCE_DIR WORKDIR
CASE: rotation-bias | leveling | gyrocompass | six-position | 24-position |
      rate-test | allan-static
"""

import json
import math
import os
import re
import shutil
import sqlite3
import subprocess
import sys

K = 4.5  # band in sigmas
DEG = math.pi / 180.0
DEGPH = DEG / 3600.0  # rad/s per deg/h
G0 = 9.80665  # the unit "ug" is 1e-6 of standard gravity
UNIT_TO_SI = {"deg": DEG, "deg/h": DEGPH, "ug": 1e-6 * G0, "ppm": 1e-6, "%": 1e-2, "deg/sqrt(h)": DEG / 60.0, "": 1.0}


# --- 3x3 algebra, by hand (the test needs nothing beyond Python) ---------------------------


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return [[1, 0, 0], [0, c, -s], [0, s, c]]


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, 0, s], [0, 1, 0], [-s, 0, c]]


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def mm(*ms):
    out = ms[0]
    for b in ms[1:]:
        out = [[sum(out[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return out


def mv(m, v):
    return [sum(m[i][k] * v[k] for k in range(3)) for i in range(3)]


def tr(m):
    return [[m[j][i] for j in range(3)] for i in range(3)]


def add(a, b):
    return [x + y for x, y in zip(a, b)]


def eye_plus(m):
    return [[m[i][j] + (1.0 if i == j else 0.0) for j in range(3)] for i in range(3)]


def inv3(m):
    a, b, c = m[0]
    d, e, f = m[1]
    g, h, i = m[2]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    adj = [[e * i - f * h, c * h - b * i, b * f - c * e], [f * g - d * i, a * i - c * g, c * d - a * f],
           [d * h - e * g, b * g - a * h, a * e - b * d]]
    return [[adj[r][k] / det for k in range(3)] for r in range(3)]


def euler(C):
    """ZYX Euler angles (roll, pitch, yaw) of C_n_b, rad."""
    return (math.atan2(C[2][1], C[2][2]), -math.asin(max(-1.0, min(1.0, C[2][0]))), math.atan2(C[1][0], C[0][0]))


def wrap_pi(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def solve(A, y):
    """Least squares by the normal equations (small, well-conditioned systems)."""
    n = len(A[0])
    M = [[sum(r[i] * r[j] for r in A) for j in range(n)] for i in range(n)]
    b = [sum(r[i] * yy for r, yy in zip(A, y)) for i in range(n)]
    for i in range(n):
        p = max(range(i, n), key=lambda r: abs(M[r][i]))
        M[i], M[p], b[i], b[p] = M[p], M[i], b[p], b[i]
        for r in range(i + 1, n):
            f = M[r][i] / M[i][i]
            for c in range(i, n):
                M[r][c] -= f * M[i][c]
            b[r] -= f * b[i]
    x = [0.0] * n
    for i in reversed(range(n)):
        x[i] = (b[i] - sum(M[i][c] * x[c] for c in range(i + 1, n))) / M[i][i]
    return x


# --- the truth model, from the truth file -------------------------------------------------

R_FACE = {"-z": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "+z": rx(math.pi), "+x": ry(math.pi / 2), "-x": ry(-math.pi / 2),
          "+y": rx(-math.pi / 2), "-y": rx(math.pi / 2)}


class Truth:

    def __init__(self, path):
        with open(path) as f:
            self.j = json.load(f)
        j = self.j
        assert j["format"] == "ratebench simulated-lab truth" and j["version"] == 1, "not a truth file"
        assert j["complete"], "the truth file is not marked complete: the lab did not stop cleanly"
        self.lat = j["site"]["latitude_rad"]
        self.g = j["site"]["gravity_mps2"]
        self.omega = j["site"]["earth_rate_radps"]
        r, p = j["table"]["base_tilt_rad"]
        self.C_n_base = mm(rz(j["table"]["heading_rad"]), ry(p), rx(r))
        self.mount = j["imu"]["mount_rad"]
        self.gyro = j["imu"]["gyro"]
        self.accel = j["imu"]["accel"]
        self.rate_hz = j["imu"]["rate_hz"]
        self.power_ups = j["power_ups"]
        self.level = j["level"]

    def C_plate_b(self, face="-z"):
        r, p, y = self.mount
        return mm(rz(y), ry(p), rx(r), R_FACE[face])

    def C_n_plate(self, inner_deg=0.0, outer_deg=0.0):
        return mm(self.C_n_base, rx(outer_deg * DEG), rz(inner_deg * DEG))

    def C_n_b(self, inner_deg=0.0, outer_deg=0.0, face="-z"):
        return mm(self.C_n_plate(inner_deg, outer_deg), self.C_plate_b(face))

    def earth_n(self):
        return [self.omega * math.cos(self.lat), 0.0, -self.omega * math.sin(self.lat)]

    def trial_span(self, n):
        """Bench seconds from power-up n (1-based) to its power-off (or to the lab's end)."""
        p = self.power_ups[n - 1]
        off = p.get("off_t_s")
        return (off if off is not None else self.j["bench_time_s"]) - p["t_s"]

    def drift(self, triad, n, t0, t1):
        """The drift's expected mean over [t0, t1] s after power-up n, and the sigma of what is left.

        m(t) = m0 exp(-t/tau) + e(t), var e(t) = sigma^2 (1 - exp(-2 t/tau)): the mean over the
        window is m0 tau/(t1-t0) (exp(-t0/tau) - exp(-t1/tau)); its residual is at most the
        stationary part at t1 (the mean of a process cannot vary more than the process)."""
        t = self.gyro if triad == "gyro" else self.accel
        m0 = self.power_ups[n - 1]["gyro_drift_radps" if triad == "gyro" else "accel_drift_mps2"]
        mean, sd = [], []
        for k in range(3):
            tau, s = t["drift_tau_s"][k], t["drift_sigma_" + ("radps" if triad == "gyro" else "mps2")][k]
            f = tau / (t1 - t0) * (math.exp(-t0 / tau) - math.exp(-t1 / tau)) if t1 > t0 else math.exp(-t0 / tau)
            mean.append(m0[k] * f)
            sd.append(s * math.sqrt(1.0 - math.exp(-2.0 * t1 / tau)))
        return mean, sd

    def gyro_reading(self, C_n_b, n, drift=(0, 0, 0)):
        """What the gyros read at rest with attitude C_n_b in turn-on n, without noise."""
        M = eye_plus(self.gyro["scale_misalignment"])
        w = mv(M, mv(tr(C_n_b), self.earth_n()))
        return add(add(w, self.power_ups[n - 1]["gyro_bias_radps"]), list(drift))

    def accel_reading(self, C_n_b, n, drift=(0, 0, 0)):
        M = eye_plus(self.accel["scale_misalignment"])
        f = mv(M, mv(tr(C_n_b), [0.0, 0.0, -self.g]))
        return add(add(f, self.power_ups[n - 1]["accel_bias_mps2"]), list(drift))


# --- running a procedure and reading what it stored ---------------------------------------


class Case:

    def __init__(self, name, rb, src, work):
        self.name, self.rb, self.src, self.work = name, rb, src, work
        self.failures = 0
        self.rows = []

    def run(self, proc, tag, args, speed=100):
        db = os.path.join(self.work, tag + ".sqlite")
        truth = os.path.join(self.work, tag + ".truth.json")
        # 100 Hz: the frames the lab computes and the runner decodes per wall second are the rate
        # times the speed; the error model is in densities, so the rate changes no band.
        for attempt in (1, 2):
            for f in (db, truth):
                if os.path.exists(f):
                    os.remove(f)
            cmd = [self.rb, "run", os.path.join(self.src, "procedures", "library", proc + ".yaml"), "--sim",
                   "--speed", str(speed), "--imu-rate", "100", "--yes", "--imu", "SIM-" + tag, "--db", db, "--json",
                   "--truth-out", truth] + args
            p = subprocess.run(cmd, cwd=self.work, capture_output=True, text=True, timeout=900)
            with open(os.path.join(self.work, tag + ".log"), "w") as f:
                f.write(p.stderr)
            # A machine too busy to keep up with the scaled clock (the process held up for a second
            # of wall time is 100 s of bench time) reads as an instrument fault: a silent IMU, a
            # level that does not settle in time. An abort is no estimate to judge: once, the run
            # is made again at half speed (a fault that is not the machine's shows again).
            if attempt == 1 and p.returncode == 3:
                why = json.loads(p.stdout).get("reason", "") if p.stdout.strip() else p.stderr[-300:]
                print("note: %s: aborted at %gx (%s); again at %gx" % (tag, speed, why, speed / 2))
                speed /= 2
                continue
            break
        # 1 is a limit's verdict (FAIL), not a fault: what this test judges is the estimates.
        if p.returncode not in (0, 1):
            sys.stdout.write(p.stderr[-3000:] + p.stdout)
            raise SystemExit("FAIL: %s: exit %d" % (" ".join(cmd), p.returncode))
        summary = json.loads(p.stdout)
        if p.returncode == 1:
            con = sqlite3.connect(db)
            for name, value, unit in con.execute(
                    "SELECT m.name, m.value, m.unit FROM measurements m JOIN trials t ON m.trial_id = t.id "
                    "WHERE t.run_id = ? AND m.verdict = 'FAIL'", (summary["run_id"],)):
                print("note: %s: the procedure's limit failed: %s = %g %s" % (tag, name, value, unit))
            con.close()
        return db, Truth(truth), summary

    def run_one_trial(self, proc, tag, args, speed=100):
        """run() of a procedure with one turn-on: (db, truth, summary, that trial's measurements)."""
        db, t, s = self.run(proc, tag, args, speed=speed)
        m, trials = self.measurements(db, s["run_id"])
        assert trials == 1 and len(t.power_ups) == 1, "%s: one trial, one power-up" % tag
        return db, t, s, m[1]

    @staticmethod
    def measurements(db, run_id):
        """{trial seq: {name: (value in SI, sigma in SI or None)}} of one run."""
        con = sqlite3.connect(db)
        out = {}
        for seq, name, value, unit, sigma, upper in con.execute(
                "SELECT t.seq, m.name, m.value, m.unit, m.sigma, m.upper_bound FROM measurements m JOIN trials t "
                "ON m.trial_id = t.id WHERE t.run_id = ? ORDER BY t.seq, m.id", (run_id,)):
            f = UNIT_TO_SI[unit]
            # A value the record left undetermined is NULL, with its upper bound (schema 5).
            v = (value * f if value is not None else None, sigma * f if sigma is not None else None)
            out.setdefault(seq, {})[name] = v
            if upper is not None:
                out[seq][name + "<"] = upper * f
                if "." in name:
                    out[seq][name.split(".", 1)[1] + "<"] = upper * f
            out[seq].setdefault(name + "[]", []).append(v)  # every one of that name, in the order stored
            if "." in name:  # "rotation.gyro_bias_x": an output without a name of its own is METHOD.KEY
                out[seq][name.split(".", 1)[1]] = v
        trials = con.execute("SELECT count(*) FROM trials WHERE run_id = ? AND state = 'complete'",
                             (run_id,)).fetchone()[0]
        con.close()
        return out, trials

    def check(self, what, est, expect, sigma, unit, scale, circle=False, band=K):
        """|est - expect| < band * sigma; the row is printed in `unit` (SI / scale)."""
        d = wrap_pi(est - expect) if circle else est - expect
        n = abs(d) / sigma if sigma > 0 and math.isfinite(d) else float("inf")
        ok = n < band
        self.failures += 0 if ok else 1
        self.rows.append("%-4s %-34s est %12.6g  truth %12.6g  diff %10.4g  sigma %9.3g %-10s %5.2f sigma%s" %
                         ("ok" if ok else "FAIL", what, est / scale, expect / scale, d / scale, sigma / scale, unit, n,
                          "" if ok else "  (band %.1f)" % band))
        return ok

    def bound(self, what, value, limit, unit, scale):
        """A sigma the estimator reports must not exceed what the model's noise allows."""
        ok = 0 < value <= limit
        self.failures += 0 if ok else 1
        self.rows.append("%-4s %-34s sigma %10.4g %-10s <= bound %10.4g (%.2f of it)" %
                         ("ok" if ok else "FAIL", what, value / scale, unit, limit / scale, value / limit))

    def upper(self, what, bound, truth, unit, scale):
        """An unresolved term's upper bound must hold the truth (and be a bound: finite, > 0)."""
        ok = bound is not None and math.isfinite(bound) and 0 < bound and truth <= bound
        self.failures += 0 if ok else 1
        self.rows.append("%-4s %-34s bound %10.4g %-10s >= truth %10.4g" %
                         ("ok" if ok else "FAIL", what, (bound or 0.0) / scale, unit, truth / scale))

    def known(self, what, ok, why):
        """A check that fails because of a bug reported elsewhere: printed, not counted."""
        self.rows.append("%-4s %-34s %s" % ("ok" if ok else "KNOWN", what, "" if ok else why))

    def finish(self):
        for r in self.rows:
            print(r)
        if self.failures:
            print("FAIL: %s: %d comparison(s) outside their band" % (self.name, self.failures))
            return 1
        print("%s: accurate against the simulated lab's truth" % self.name)
        return 0


# --- the cases ----------------------------------------------------------------------------

WARMUP = 5.0


def rotation_bias(c):
    """The rotation method at four headings: gyro biases and the azimuth of body x before the turn.

    Truth: at rest the gyros read (I + M) C_b_n w_ie + b + b_on + m(t). The method models
    C_b_n w_ie + bias, so the bias it should find is b + b_on + m + M C_b_n w_ie (the last
    averaged over the two headings; under 0.002 deg/h for a tactical unit). Azimuth: the yaw
    of C_n_b at table zero (homed), compared on the circle. Sigma bound: the azimuth's
    white-noise floor N sqrt(1/T1 + 1/T2) / (2 |sin(alpha/2)| Omega cos L) (rotation_method.h),
    at most twice that; each bias at most 2 N / sqrt(T) (twice a mean over one record)."""
    static, turn = 120.0, 90.0
    for heading in (0, 30, 179, 359):
        tag = "rotation-%d" % heading
        # A seed per heading: four turn-ons, four draws of the turn-on bias.
        db, t, s, est = c.run_one_trial("rotation-bias", tag, [
            "--heading", str(heading), "--seed", str(heading + 1), "--set", "warmup=%gs" % WARMUP, "--set",
            "static=%gs" % static])
        C0, C1 = t.C_n_b(0.0), t.C_n_b(turn)
        span = t.trial_span(1)
        drift, drift_sd = t.drift("gyro", 1, WARMUP, span)
        M = t.gyro["scale_misalignment"]
        leak = [0.5 * (a + b) for a, b in zip(mv(M, mv(tr(C0), t.earth_n())), mv(M, mv(tr(C1), t.earth_n())))]
        bias = add(add(t.power_ups[0]["gyro_bias_radps"], drift), leak)
        N = t.gyro["white_radpsqrts"]
        for k, ax in enumerate("xyz"):
            v, sg = est["gyro_bias_" + ax]
            c.check("%d deg: gyro_bias_%s" % (heading, ax), v, bias[k], math.hypot(sg, drift_sd[k]), "deg/h", DEGPH)
            c.bound("%d deg: gyro_bias_%s" % (heading, ax), sg, 2.0 * N[k] / math.sqrt(static), "deg/h", DEGPH)
        W = t.omega * math.cos(t.lat)
        s2 = abs(math.sin(turn * DEG / 2))
        floor = max(N[0], N[1]) * math.sqrt(2.0 / static) / (2 * s2 * W)
        # A drift change between the two records turns the horizontal readings too.
        dm = max(t.gyro["drift_sigma_radps"][:2]) * math.sqrt(2.0 * (static + 10.0) / min(t.gyro["drift_tau_s"][:2]))
        v, sg = est["azimuth"]
        c.check("%d deg: azimuth" % heading, v, euler(C0)[2], math.hypot(sg, dm / (2 * s2 * W)), "deg", DEG,
                circle=True)
        c.bound("%d deg: sigma azimuth" % heading, sg, 2.0 * floor, "deg", DEG)
        v, sg = est["rotation"]
        c.check("%d deg: rotation" % heading, v, turn * DEG, sg, "deg", DEG)
        # Eq. 22's checks are differences of angles: on the circle, at most 180 deg.
        v = est["check_azimuth"][0]
        c.bound("%d deg: check_azimuth" % heading, max(v, 1e-12), math.pi, "deg", DEG)
        # The calibrated test: two periods, one turn, and the table's encoder angle (the runner passes
        # it): 3 degrees of freedom; its p-value is a probability.
        c.bound("%d deg: check_p_value" % heading, max(est["check_p_value"][0], 1e-300), 1.0, "", 1.0)
        dof = est["check_dof"][0]
        c.failures += 0 if dof == 3 else 1
        c.rows.append("%-4s %-34s %g (3: 2 periods, 1 turn, encoder)" % ("ok" if dof == 3 else "FAIL",
                                                                         "%d deg: check_dof" % heading, dof))


def leveling(c):
    """Tilts at four headings: the IMU's from its accelerometers and the level's.

    Truth: the accelerometers read f = (I + M) C_b_n [0, 0, -g] + b + b_on + m; the runner's
    tilt is roll = atan2(-f_y, -f_z), pitch = atan2(f_x, hypot(f_y, f_z)), so the truth is that
    of the expected f, with C_n_b from the heading, the base tilt, the table angle and the
    mounting (the accelerometer bias tilts it by b/g, as the estimation notes say). Sigma:
    white density N_a over the record T, sqrt(N_a^2/T + drift residual^2) / g. The level reads
    the plate's ZYX roll and pitch plus its bias, about one reading a second of bench time
    during the record, each with its noise: sigma = noise / sqrt(n), n the readings per record
    the level stream holds."""
    static = 10.0
    # 50x: the level answers requests over TCP, and "level-stable" must see a reading a second
    # of bench time within its 60 s (0.6 s of wall time at 100x) on a busy machine too.
    db, t, s, est = c.run_one_trial("leveling", "leveling", [
        "--set", "trials=1", "--set", "warmup=%gs" % WARMUP, "--set", "static=%gs" % static], speed=50)
    drift, drift_sd = t.drift("accel", 1, WARMUP, t.trial_span(1))
    Na = t.accel["white_mpspsqrts"]
    headings = (0, 90, 180, 270)
    # The level's readings during the records, as stored (its stream): the mean of a record has
    # noise / sqrt(readings per record).
    con = sqlite3.connect(db)
    readings = con.execute("SELECT sum(c.n) FROM chunks c JOIN streams s ON c.stream_id = s.id JOIN trials t ON "
                           "s.trial_id = t.id WHERE s.kind = 'level' AND t.run_id = ?", (s["run_id"],)).fetchone()[0]
    con.close()
    per_record = readings / len(headings)
    assert per_record >= 2, "%s level readings in %d records" % (readings, len(headings))
    # The names carry the heading ("roll@0 deg"): the runner substitutes $heading in output names.
    named = "roll@0 deg" in est
    assert named, "the outputs' names do not carry the heading: %s" % sorted(est)

    def at(key, i):
        return est["%s@%d deg" % (key, headings[i])] if named else est[key + "@$heading[]"][i]

    for i, h in enumerate(headings):
        f = t.accel_reading(t.C_n_b(h), 1, drift)
        roll, pitch = math.atan2(-f[1], -f[2]), math.atan2(f[0], math.hypot(f[1], f[2]))
        sf = [math.sqrt(Na[k]**2 / static + drift_sd[k]**2) / t.g for k in range(3)]
        c.check("%d deg: roll (accelerometers)" % h, at("roll", i)[0], roll, sf[1], "arcsec", DEG / 3600)
        c.check("%d deg: pitch (accelerometers)" % h, at("pitch", i)[0], pitch, sf[0], "arcsec", DEG / 3600)
        lr, lp, _ = euler(t.C_n_plate(h))
        ls = t.level["noise_rad"] / math.sqrt(per_record)
        c.check("%d deg: level_x" % h, at("level_x", i)[0], lr + t.level["bias_rad"][0], ls, "arcsec",
                DEG / 3600)
        c.check("%d deg: level_y" % h, at("level_y", i)[0], lp + t.level["bias_rad"][1], ls, "arcsec",
                DEG / 3600)


def gyrocompass(c):
    """Stationary alignment at two turn-ons: the azimuth.

    A static gyrocompass cannot tell the east gyro error eps_E from a heading error: it
    finds north where the measured horizontal rate points, turned east by eps_E / W
    (W = Omega cos L), so the yaw it should report is yaw_true - eps_E / W, with eps =
    C_n_b (b + b_on + m + M C_b_n w_ie). That prediction is held to the white-noise floor of
    the estimation notes, N / (sqrt(T) W), with the drift's residual; the yaw against the
    true heading is held to the estimator's own sigma (it must own up to the bias it cannot
    see), and that sigma must not exceed twice what the model's largest bias per axis,
    sqrt(max |b|^2 + max sigma_on^2), can do to the azimuth."""
    align = 120.0
    db, t, s = c.run("gyrocompass", "gyrocompass", ["--set", "trials=2", "--set", "warmup=%gs" % WARMUP, "--set",
                                                    "align=%gs" % align, "--set", "off_time=2s"])
    m, trials = c.measurements(db, s["run_id"])
    assert trials == 2 and len(t.power_ups) == 2
    C = t.C_n_b(0.0)
    yaw = euler(C)[2]
    W = t.omega * math.cos(t.lat)
    N = max(t.gyro["white_radpsqrts"][:2])
    for n in (1, 2):
        est = m[n]
        drift, drift_sd = t.drift("gyro", n, WARMUP, WARMUP + align)
        w_b = t.gyro_reading(C, n, drift)
        eps_n = add(mv(C, w_b), [-x for x in t.earth_n()])
        v, sg = est["yaw"]
        expect = yaw - eps_n[1] / W
        floor = math.hypot(N / math.sqrt(align), max(drift_sd[:2])) / W
        c.check("trial %d: yaw - east bias / W" % n, v, expect, floor, "deg", DEG, circle=True)
        c.check("trial %d: yaw against the truth" % n, v, yaw, sg, "deg", DEG, circle=True)
        whole = math.hypot(max(abs(b) for b in t.gyro["bias_radps"]), max(t.gyro["turn_on_sigma_radps"]))
        c.bound("trial %d: sigma yaw" % n, sg, 2.0 * whole / W, "deg", DEG)


def multiposition(c, proc, tag, static, positions, args, model_matrix, matrix_known=None, gyro_one_mounting=None):
    """Accelerometer calibration of a multi-position procedure against the error model.

    The calibration file says corrected = matrix (raw - bias). At each labelled position
    the accelerometers read raw_i = (I + M) C_b_n,i [0, 0, -g] + b + b_on + m (C_b_n,i from
    the heading, base tilt, table angles, mounting and fixture face of that position), while
    the fit takes the specific force to be g up_i exactly. Two truths:
      * the error model itself: bias b + b_on + m (m the drift's expected mean), scale
        factors M_ii (the mounting changes a diagonal only at second order);
      * what a fit of raw_i = K g up_i + b must find from those noise-free readings (least
        squares, matrix = K^-1): the error model seen through the geometry the procedure
        does not know (a tilted base leaks g tilt into the biases and misalignments, the
        mounting goes into the misalignments). Every estimate, misalignments included, is
        held to it within its stored sigma (drift residual added): that tests the fit.
    The biases and scale factors are also held to the bare error model within their stored
    sigmas (the biases printed as KNOWN where matrix_known says the geometry moves them
    beyond what the fit can see), and so is the whole matrix where one mounting holds for every position (six
    positions: C_plate_b (I + M)^-1; on the 24-position fixture each face turns the
    mounting); the fit's truth against the bare model is printed (on a tilted base the
    six-position fit cannot be consistent: its misfit, and so its stored sigma, grows).
    Sigma bound: each record's mean has white noise N_a / sqrt(T) and the drift's residual,
    and the noise-free fit leaves a misfit s_geo (its residual rms); with n records and n_j
    of them with axis j vertical, the noise's share of a bias is (N_a^2 / T + drift^2) / n, of
    a matrix entry of column j the same over n_j (and g^2). The misfit is one tilt for the
    records of one group, those with the same label, mounting (fixture face) and outer angle,
    which differ by turns about the vertical only (a 24-position face's four headings): it
    averages over groups, not records, s_geo^2 / m (m groups; m_j with axis j vertical). The
    stored sigmas (from the fit's own residuals) may be at most 3 times that."""
    db, t, s, est = c.run_one_trial(proc, tag, args)
    cal = read_calibration(os.path.join(c.work, tag + "-cal.yaml"))
    drift, drift_sd = t.drift("accel", 1, WARMUP, t.trial_span(1))
    rows, ys, n_vertical, groups = [], [[], [], []], [0, 0, 0], {}
    for label, inner, outer, face in positions:
        up = {"+x": [1, 0, 0], "-x": [-1, 0, 0], "+y": [0, 1, 0], "-y": [0, -1, 0], "+z": [0, 0, 1],
              "-z": [0, 0, -1]}[label]
        n_vertical = [n + abs(u) for n, u in zip(n_vertical, up)]
        groups[(label, outer, face)] = up
        raw = t.accel_reading(t.C_n_b(inner, outer, face), 1, drift)
        rows.append([t.g * u for u in up] + [1.0])
        for k in range(3):
            ys[k].append(raw[k])
    Kfit, bfit, s_geo = [], [], []
    for k in range(3):
        p = solve(rows, ys[k])
        Kfit.append(p[:3])
        bfit.append(p[3])
        res = [sum(r[j] * p[j] for j in range(4)) - y for r, y in zip(rows, ys[k])]
        s_geo.append(math.sqrt(sum(e * e for e in res) / (len(rows) - 4)))
    T = inv3(Kfit)
    model_b = add(t.power_ups[0]["accel_bias_mps2"], drift)
    M = t.accel["scale_misalignment"]
    Na = t.accel["white_mpspsqrts"]
    n = len(positions)
    m_vertical = [sum(abs(up[j]) for up in groups.values()) for j in range(3)]
    s_noise = [math.sqrt(Na[k]**2 / static + drift_sd[k]**2) for k in range(3)]
    bias_bound = [3.0 * math.sqrt(s_noise[k]**2 / n + s_geo[k]**2 / len(groups)) for k in range(3)]
    ug = 1e-6 * G0
    for k, ax in enumerate("xyz"):
        v, sg = cal["accel"]["bias"][k], cal["accel"]["bias_sigma"][k]
        c.check("accel bias %s (fit truth)" % ax, v, bfit[k], math.hypot(sg, drift_sd[k]), "ug", ug)
        c.bound("accel bias %s" % ax, sg, bias_bound[k], "ug", ug)
        if matrix_known is None:
            c.check("accel bias %s (error model)" % ax, v, model_b[k], math.hypot(sg, drift_sd[k]), "ug", ug)
        else:  # the tilt the fit cannot see moves the biases too (fit truth above)
            n_sig = abs(v - model_b[k]) / math.hypot(sg, drift_sd[k])
            c.known("accel bias %s (error model)" % ax, n_sig < K, "est %+.1f ug, error model %+.1f ug: %.1f sigma; %s"
                    % (v / ug, model_b[k] / ug, n_sig, matrix_known))
        # The stored measurement is the file's bias.
        c.check("stored accel_bias_%s = file" % ax, est["accel_bias_" + ax][0], v, 1e-3 * ug, "ug", ug)
    for i in range(3):
        for j in range(3):
            sg = cal["accel"]["matrix_sigma"][i][j]
            drift_rel = drift_sd[i] / t.g  # a drift change between records reads as scale or misalignment
            one = 1.0 if i == j else 0.0  # printed off the identity
            what = "accel matrix[%d][%d] (%s)" % (i, j, "scale" if i == j else "misalignment")
            c.check(what, cal["accel"]["matrix"][i][j] - one, T[i][j] - one, math.hypot(sg, drift_rel), "ppm", 1e-6)
            c.bound(what, sg, 3.0 * math.sqrt(s_noise[i]**2 / n_vertical[j] + s_geo[i]**2 / m_vertical[j]) / t.g, "ppm",
                    1e-6)
            if model_matrix is None:
                continue
            mt = model_matrix(t)[i][j]
            v = cal["accel"]["matrix"][i][j]
            if matrix_known is None:
                c.check(what + " model", v - one, mt - one, math.hypot(sg, drift_rel), "ppm", 1e-6)
            else:
                n_sig = abs(v - mt) / math.hypot(sg, drift_rel)
                c.known(what + " model", n_sig < K, "est %+.1f ppm, error model %+.1f ppm: %.1f sigma; %s" %
                        ((v - one) * 1e6, (mt - one) * 1e6, n_sig, matrix_known))
    covariance_checks(c, cal, "accel")
    for k, ax in enumerate("xyz"):
        v, sg = est["accel_scale_" + ax]
        sig = math.hypot(sg, drift_sd[k] / t.g)
        c.check("stored accel_scale_%s (fit truth)" % ax, v, 1.0 / T[k][k] - 1.0, sig, "ppm", 1e-6)
        c.check("accel_scale_%s (error model M_ii)" % ax, v, M[k][k], sig, "ppm", 1e-6)
    model_T = model_matrix(t) if model_matrix else inv3(eye_plus(M))
    print("%s: the fit's truth against the bare error model (what the geometry does to it):" % tag)
    for i in range(3):
        print("  matrix row %d: fit truth [%s] error model %s[%s] (ppm off identity)" %
              (i, ", ".join("%+8.1f" % ((T[i][j] - (i == j)) * 1e6) for j in range(3)),
               "" if model_matrix else "(I + M)^-1 ",
               ", ".join("%+8.1f" % ((model_T[i][j] - (i == j)) * 1e6) for j in range(3))))
    print("  noise-free misfit of the fit per axis: %s ug" % ", ".join("%.1f" % (x / ug) for x in s_geo))
    print("  bias: fit truth - model b + b_on + m: %s ug" % ", ".join("%+.1f" % ((bfit[k] - model_b[k]) / ug)
                                                                        for k in range(3)))
    if gyro_one_mounting is not None:
        gyro_calibration(c, t, cal, est, static, gyro_one_mounting)
    if "heading" in est:
        # The heading the gyros found: the azimuth of body x at the first position (table zero).
        v, sg = est["heading"]
        c.check("heading (estimated by the gyros)", v, euler(t.C_n_b(0, 0, positions[0][3]))[2], sg, "deg", DEG,
                circle=True)


def covariance_checks(c, cal, triad):
    """The file carries the full covariance of [bias, matrix row-major] (docs/procedures.md): its
    diagonal is the sigmas' square, it is symmetric, and it is a covariance (Cholesky succeeds)."""
    cov = cal[triad].get("covariance", [])
    c.check("%s covariance is 12 x 12" % triad, len(cov) * 100 + (len(cov[0]) if cov else 0), 1212, 0.5, "", 1.0)
    if len(cov) != 12:
        return
    sig = cal[triad]["bias_sigma"] + [x for row in cal[triad]["matrix_sigma"] for x in row]
    worst = max(abs(cov[i][i] - sig[i]**2) / sig[i]**2 for i in range(12))
    c.check("%s covariance diagonal = sigma^2" % triad, worst, 0.0, 1e-9, "", 1.0)
    asym = max(abs(cov[i][j] - cov[j][i]) / math.sqrt(cov[i][i] * cov[j][j]) for i in range(12) for j in range(12))
    c.check("%s covariance symmetric" % triad, asym, 0.0, 1e-9, "", 1.0)
    L = [[0.0] * 12 for _ in range(12)]
    pd = True
    for i in range(12):
        for j in range(i + 1):
            v = cov[i][j] - sum(L[i][m] * L[j][m] for m in range(j))
            if i == j:
                pd = pd and v > 0
                L[i][i] = math.sqrt(max(v, 1e-300))
            else:
                L[i][j] = v / L[j][j]
    c.check("%s covariance positive definite" % triad, 0.0 if pd else 1.0, 0.0, 0.5, "", 1.0)


def gyro_calibration(c, t, cal, est, static, one_mounting):
    """The gyro calibration of a multi-position procedure with recorded turns, against the truth.

    The gyros read raw = (I + M) w_b + b + b_on + m (w_b the body rate: the table's turns and the
    earth's rate), and the fit takes the labelled (plate, or fixture) axes for the body axes, so
    with one mounting C_plate_b for every position it must find raw = K w_plate + bias with
    K = (I + M) C_plate_b^T (the mounting goes into the misalignments, at second order into the
    scale factors) and bias = b + b_on + m (m the drift's expected mean). Every estimate is held
    within K sigmas of its stored sigma, the drift's residual added (scale factors and
    misalignments: the residual over the 360 deg of a turn is negligible). On the fixture each
    face turns the mounting: only the biases and scale factors have one truth then. Sigma bound
    for a bias: at most twice the white-noise floor of a single static record, N / sqrt(T)."""
    drift, drift_sd = t.drift("gyro", 1, WARMUP, t.trial_span(1))
    M = t.gyro["scale_misalignment"]
    N = t.gyro["white_radpsqrts"]
    K_true = mm(eye_plus(M), tr(t.C_plate_b()))
    T_true = inv3(K_true)
    b_true = add(t.power_ups[0]["gyro_bias_radps"], drift)
    g = cal.get("gyro")
    c.check("gyro calibration in the file", 0.0 if g else 1.0, 0.0, 0.5, "", 1.0)
    if not g:
        return
    for k, ax in enumerate("xyz"):
        v, sg = g["bias"][k], g["bias_sigma"][k]
        c.check("gyro bias %s" % ax, v, b_true[k], math.hypot(sg, drift_sd[k]), "deg/h", DEGPH)
        c.bound("gyro bias %s" % ax, sg, 2.0 * N[k] / math.sqrt(static), "deg/h", DEGPH)
        c.check("stored gyro_bias_%s = file" % ax, est["gyro_bias_" + ax][0], v, 1e-6 * DEGPH, "deg/h", DEGPH)
        v, sg = est["gyro_scale_" + ax]
        c.check("stored gyro_scale_%s" % ax, v, K_true[k][k] - 1.0, sg, "ppm", 1e-6)
    for i in range(3):
        for j in range(3):
            if not one_mounting:
                continue
            one = 1.0 if i == j else 0.0
            what = "gyro matrix[%d][%d] (%s)" % (i, j, "scale" if i == j else "misalignment")
            c.check(what, g["matrix"][i][j] - one, T_true[i][j] - one, g["matrix_sigma"][i][j], "ppm", 1e-6)
            if i != j:
                v, sg = est["gyro_misalignment_" + "xyz"[i] + "xyz"[j]]
                c.check("stored gyro_misalignment_%s%s" % ("xyz"[i], "xyz"[j]), v, K_true[i][j], sg, "ppm", 1e-6)
    covariance_checks(c, cal, "gyro")


def yaml_float(x):
    """A YAML float, with its spellings of infinity and not-a-number (.inf, -.inf, .nan)."""
    special = {".inf": math.inf, "-.inf": -math.inf, ".nan": math.nan}
    x = x.strip().lower()
    return special[x] if x in special else float(x)


def read_calibration(path):
    """The calibration file the positions estimate writes (a fixed, simple YAML layout)."""
    out, triad, key = {}, None, None
    with open(path) as f:
        for line in f:
            line = line.split("#")[0].rstrip()
            if not line.strip():
                continue
            if re.match(r"^(accel|gyro):$", line):
                triad = line[:-1]
                out[triad] = {}
                continue
            mkey = re.match(r"^  (\w+):\s*(.*)$", line)
            if mkey and triad:
                key, rest = mkey.group(1), mkey.group(2)
                out[triad][key] = [yaml_float(x) for x in rest.strip("[]").split(",")] if rest else []
                continue
            mrow = re.match(r"^    - \[(.*)\]$", line)
            if mrow and triad and key:
                out[triad][key].append([yaml_float(x) for x in mrow.group(1).split(",")])
    return out


def six_position(c):
    static = 20.0
    # (label, inner deg, outer deg, fixture face): the procedure's sequence of positions (-z
    # again after the full turns about z and x, +x again after those about y).
    positions = [("-z", 0, 0, "-z"), ("-z", 0, 0, "-z"), ("+z", 0, 180, "-z"), ("-y", 0, 90, "-z"),
                 ("-x", 90, 90, "-z"), ("+y", 180, 90, "-z"), ("+x", 270, 90, "-z"), ("+x", 270, 90, "-z")]
    # One mounting for every position: the matrix carries it, C_plate_b (I + M)^-1.
    multiposition(c, "six-position", "six-position", static, positions,
                  ["--set", "warmup=%gs" % WARMUP, "--set", "static=%gs" % static, "--set",
                   "calibration=six-position-cal.yaml"],
                  lambda t: mm(t.C_plate_b(), inv3(eye_plus(t.accel["scale_misalignment"]))),
                  "the six positions take gravity along the labelled axis, but the base is tilted: its tilt goes "
                  "into the misalignments (and g tilt into the biases) and the fit cannot see it (procedures/library/"
                  "six-position.yaml with the positions estimate, estimation/src/multiposition.cc)",
                  gyro_one_mounting=True)


def position_24(c):
    static = 10.0
    positions = []
    for face in ("-z", "+z", "-x", "+x", "-y", "+y"):
        for h in (0, -90, -180, -270):
            positions.append((face, h, 0, face))
    # The fixture turns the mounting with each face: no one matrix of the error model holds for
    # every position, so the misalignments are held to the fit's truth only.
    multiposition(c, "24-position", "24-position", static, positions,
                  ["--set", "warmup=%gs" % WARMUP, "--set", "static=%gs" % static, "--set",
                   "calibration=24-position-cal.yaml"], None, gyro_one_mounting=False)


def rate_test(c):
    """Per-axis rate test: z on the inner axis, x and y on the tilt axis (inner at 0 and -90 deg).

    Truth: turning at rate R about the plate's unit vector u (z: [0, 0, 1]; x: the base's x seen
    from the plate at inner 0, [1, 0, 0]; y: at inner -90 deg, Rz(-90)^T [1, 0, 0] = [0, 1, 0])
    the gyros read (I + M) (R u_b + C_b_n w_ie) + b + b_on + m, u_b = C_plate_b^T u. The fit
    y_a = b + S x + a |x| with x = R + w_ie . u_n should find S = [(I + M) u_b]_a, a = 0 (the
    model is linear: asymmetry 0, nonlinearity 0) and, with the earth's rate along the axis
    removed, bias_a = b_a + b_on,a + m_a (the earth rate across the axis turns with the table
    and leaks through the misalignment and mounting at under 0.002 deg/h; the base's tilt moves
    the axis by 0.01 deg, 0.003 deg/h). Sigma: each record's mean has s = N / sqrt(T). For the
    symmetric rates x_i the slope is orthogonal to [1, |x|]: sigma(S) = s / sqrt(sum x_i^2); a
    and b come from the line in |x|: sigma(a) = s / sqrt(Suu), Suu = sum (|x_i| - mean)^2, so
    sigma(A = 2 a / S) = 2 s / sqrt(Suu); sigma(b) = s sqrt(1/n + mean^2 / Suu). The drift's
    change across the test adds drift_sd over the rate span to the slope and drift_sd to the
    bias. Nonlinearity (truth 0): the worst of six residuals, each of sigma at most s, is
    held to K s over full scale."""
    dwell = 5.0
    heading = 70.0
    rates = [10, -10, 30, -30, 50, -50]
    db, t, s, est = c.run_one_trial("rate-test", "rate-test", [
        "--heading", str(heading), "--set", "warmup=%gs" % WARMUP, "--set", "dwell=%gs" % dwell, "--set",
        "heading=%g deg" % heading])
    M = eye_plus(t.gyro["scale_misalignment"])
    x = [r * DEG for r in rates]
    n = len(x)
    sxx = sum(v * v for v in x)
    u = [abs(v) for v in x]
    umean = sum(u) / n
    suu = sum((v - umean)**2 for v in u)
    fs = max(u)
    drift, drift_sd = t.drift("gyro", 1, WARMUP, t.trial_span(1))
    for a, ax, u_plate in ((0, "x", [1.0, 0.0, 0.0]), (1, "y", [0.0, 1.0, 0.0]), (2, "z", [0.0, 0.0, 1.0])):
        N = t.gyro["white_radpsqrts"][a]
        sm = N / math.sqrt(dwell)
        u_b = mv(tr(t.C_plate_b()), u_plate)
        S = mv(M, u_b)[a]
        sig_k = math.hypot(sm / math.sqrt(sxx), drift_sd[a] / (max(x) - min(x)))
        c.check("scale_factor_" + ax, est["scale_factor_" + ax][0], S - 1.0, sig_k, "ppm", 1e-6)
        sig_a = math.hypot(2.0 * sm / math.sqrt(suu), 2.0 * drift_sd[a] / fs)
        c.check("asymmetry_" + ax, est["asymmetry_" + ax][0], 0.0, sig_a, "ppm", 1e-6)
        bias = t.power_ups[0]["gyro_bias_radps"][a] + drift[a]
        sig_b = math.hypot(sm * math.sqrt(1.0 / n + umean**2 / suu), drift_sd[a])
        c.check("bias_" + ax, est["bias_" + ax][0], bias, sig_b, "deg/h", DEGPH)
        c.bound("nonlinearity_" + ax, est["nonlinearity_" + ax][0], K * math.hypot(sm, drift_sd[a]) / fs, "ppm",
                1e-6)
        # The fit's own 1-sigmas are there (never 0) and no larger than twice the noise's.
        c.bound("sigma scale_factor_" + ax, est["scale_factor_" + ax][1] or 0.0, 2.0 * sig_k, "ppm", 1e-6)
        c.bound("sigma asymmetry_" + ax, est["asymmetry_" + ax][1] or 0.0, 2.0 * sig_a, "ppm", 1e-6)
        c.bound("sigma bias_" + ax, est["bias_" + ax][1] or 0.0, 2.0 * sig_b, "deg/h", DEGPH)
        c.bound("sigma nonlinearity_" + ax, est["nonlinearity_" + ax][1] or 0.0, 2.0 * sm / fs, "ppm", 1e-6)


def allan_static(c):
    """Allan deviation of a static record: angle random walk and bias instability (MEMS grade).

    ARW: IEEE 952's N is the white rate noise density, the model's `white` (rad/s/sqrt(Hz) =
    rad/sqrt(s)), whatever the drift does (at short tau the Allan variance is N^2 / tau).
    The fit leans on the short cluster times; it is at least as good as the Allan deviation
    at tau = 0.1 s alone, whose relative sigma for white noise is 1 / sqrt(2 (T/tau - 1)).
    Bias instability: for a first-order Gauss-Markov drift (sigma, Tc) the Allan variance is
      2 sigma^2 Tc / tau (1 - Tc / (2 tau) (3 - 4 exp(-tau/Tc) + exp(-2 tau/Tc)))
    (IEEE 952 Annex C), whose deviation peaks at 0.6174 sigma at tau = 1.893 Tc, i.e.
    B = 0.6174 sigma / sqrt(2 ln 2 / pi) = 0.929 sigma on a record long against Tc. On a
    record of T the IEEE 952 fit (N^2/tau + (2 ln 2/pi) B^2 + K^2 tau/3) sees only cluster
    times up to T/3, so its B is less: the truth used is that fit made here on the model's
    exact curve (white plus drift) at the estimator's cluster times, weighted by sqrt(edf)
    with edf = 1.5 T/tau (white FM, overlapping). Its sigma: near its peak the drift's Allan
    deviation is flat, flicker-FM-like; NIST SP 1065 gives the overlapping estimator there
    edf = 5 r / (4 (1 + 3/r)), r = T / (1.893 Tc), so B (a square root of a variance) has
    relative sigma 1 / sqrt(2 edf), compared in logarithm (0.30 for an hour of a 300 s drift).

    The run stores each term as the fit gives it: a number with the fit's own 1-sigma, or,
    when the record does not resolve it, no number and an upper bound (schema 5). A number
    is held to K of its own sigma (which must also be no larger than the noise allows, so a
    wide sigma cannot pass anything); a bound must hold the truth."""
    duration = 3600.0
    db, t, s, est = c.run_one_trial("allan-static", "allan-static", [
        "--grade", "mems", "--set", "warmup=%gs" % WARMUP, "--set", "duration=%gs" % duration], speed=100)
    for k, ax in enumerate("xyz"):
        N = t.gyro["white_radpsqrts"][k]
        rel = 1.0 / math.sqrt(2.0 * (duration / 0.1 - 1.0))
        n_est, n_sig = est["arw_" + ax]
        assert n_est is not None and n_sig, "arw_%s: white noise over an hour is always resolved, with a sigma" % ax
        # Within the fit's own 1-sigma, which must be there and no larger than what the noise
        # allows (the Allan deviation at 0.1 s alone gives rel; the fit uses every tau).
        c.check("arw_%s" % ax, n_est, N, n_sig, "deg/sqrt(h)", DEG / 60.0)
        c.bound("sigma arw_%s" % ax, n_sig, 2.0 * rel * N, "deg/sqrt(h)", DEG / 60.0)
        sig, tc = t.gyro["drift_sigma_radps"][k], t.gyro["drift_tau_s"][k]
        b_fit = ieee952_fit_b(N, sig, tc, duration, t.rate_hz)
        r = duration / (1.893 * tc)  # record lengths per cluster time at the drift's peak
        edf = 5.0 * r / (4.0 * (1.0 + 3.0 / r))  # NIST SP 1065, overlapping Allan, flicker FM (a plateau)
        rel_b = 1.0 / math.sqrt(2.0 * edf)
        print("bias instability %s: model sigma %.4g deg/h, B(long record) = 0.929 sigma = %.4g deg/h, "
              "B(fit over T = %g s) = %.4g deg/h" % (ax, sig / DEGPH, 0.929 * sig / DEGPH, duration, b_fit / DEGPH))
        # The fit's own verdict: a number with its 1-sigma, or an upper bound.
        b, sb = est["bias_instability_" + ax]
        if b is not None:
            # Compared in log (B positive, its error relative) within the fit's own relative
            # sigma, and that sigma no smaller than the record allows (rel_b) would be
            # overconfident: it must not be absurdly large either (5 x rel_b).
            c.check("ln bias_instability_%s (%.3g deg/h)" % (ax, b / DEGPH), math.log(b), math.log(b_fit),
                    sb / b, "(ln)", 1.0)
            c.bound("rel sigma bias_instability_%s" % ax, sb / b, 5.0 * rel_b, "", 1.0)
        else:
            ub = est["bias_instability_" + ax + "<"]
            # Not resolved: the bound must hold the truth (both readings of it).
            c.upper("bias_instability_%s" % ax, ub, b_fit, "deg/h", DEGPH)


def avar_gm(tau, s, tc):
    x = tau / tc
    return 2 * s * s * tc / tau * (1 - tc / (2 * tau) * (3 - 4 * math.exp(-x) + math.exp(-2 * x)))


def ieee952_fit_b(N, sig, tc, T, rate):
    n = int(T * rate)
    ms, k = [], 0
    while True:
        mcl = int(math.floor(2**(k / 4.0)))
        k += 1
        if mcl > n // 3:
            break
        if not ms or mcl != ms[-1]:
            ms.append(mcl)
    pts = [(mcl / rate, N * N * rate / mcl + avar_gm(mcl / rate, sig, tc), 1.5 * n / mcl) for mcl in ms]
    best = None
    for mask in range(1, 8):
        cols = [j for j in range(3) if mask >> j & 1]
        A, y = [], []
        for tau, av, edf in pts:
            w = math.sqrt(edf) / av
            basis = [1 / tau, 1.0, tau]
            A.append([w * basis[j] for j in cols])
            y.append(w * av)
        x = solve(A, y)
        if any(v < 0 for v in x):
            continue
        cost = sum((sum(r[j] * x[j] for j in range(len(cols))) - yy)**2 for r, yy in zip(A, y))
        if best is None or cost < best[0]:
            full = [0.0, 0.0, 0.0]
            for j, col in enumerate(cols):
                full[col] = x[j]
            best = (cost, math.sqrt(full[1] * math.pi / (2 * math.log(2))))
    return best[1]


CASES = {"rotation-bias": rotation_bias, "leveling": leveling, "gyrocompass": gyrocompass,
         "six-position": six_position, "24-position": position_24, "rate-test": rate_test,
         "allan-static": allan_static}


def main():
    if len(sys.argv) != 5 or sys.argv[1] not in CASES:
        raise SystemExit(__doc__)
    name, rb, src, work = sys.argv[1], *(os.path.abspath(a) for a in sys.argv[2:])
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    c = Case(name, rb, src, work)
    CASES[name](c)
    return c.finish()


if __name__ == "__main__":
    sys.exit(main())
