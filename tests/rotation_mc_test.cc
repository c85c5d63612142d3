// The rotation method against an independent simulator: its own earth
// rate, gravity, rotation about the table axis and sensor errors, written out
// here (no core/earth.h, no drivers_sim). Monte Carlo over grades, headings
// 0-360 deg, turns of 90-180 deg either way, latitudes, tilts, two-period and
// four-position logs, with and without the table's encoder angle:
//   - every estimate's error against its reported sigma (RMS of error/sigma
//     within 0.8-1.25; the biases against the bias averaged over the static
//     periods the estimator used);
//   - the usable test's false-alarm rate within the exact binomial band of
//     its stated 1 %;
//   - its power against a 6 deg/h gyro-bias jump between the periods.

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <random>
#include <vector>

#include "ratebench/estimation/rotation_method.h"
#include "ratebench/testutil/monte_carlo.h"

namespace ratebench::estimation {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr double kDegph = kDeg / 3600.0;  // rad/s per deg/h
// The earth's sidereal rate, 15.041067 deg/h, and WGS-84 normal gravity
// (Somigliana), written out here rather than taken from core/earth.h.
constexpr double kOmega = 15.041067 * kDegph;
constexpr double kEncoderDeg = 0.001;  // the table encoder's accuracy, 1-sigma
double gravity(double lat) {
  const double s2 = std::sin(lat) * std::sin(lat);
  return 9.7803253359 * (1.0 + 0.00193185265241 * s2) / std::sqrt(1.0 - 0.00669437999013 * s2);
}

Eigen::Matrix3d axis_angle(const Eigen::Vector3d& a, double t) { return Eigen::AngleAxisd(t, a).toRotationMatrix(); }

struct Grade {
  const char* name;
  double white_degpsqrth;  // angle random walk
  double gm_sigma_degph, gm_tau_s;
  double rrw_degphpsqrth;  // rate random walk
  double turn_on_degph, constant_degph;
  double scale_sigma, misalign;  // the gyro scale errors are drawn from N(0, scale_sigma), its stated prior
  double accel_white_ug, accel_bias_ug;
  bool give_drift;  // hand the estimator the drift figures (else the default: from the data)
};

// Grades of the project's simulated lab, each written out again here.
constexpr Grade kNav{"nav", 0.002, 0.001, 3600.0, 0.0, 0.002, 0.003, 2e-5, 2e-6, 10.0, 25.0, false};
constexpr Grade kTactical{"tactical", 0.05, 0.05, 750.0, 0.0, 0.5, 1.0, 3e-4, 5e-5, 50.0, 300.0, false};
constexpr Grade kMems{"mems", 0.3, 3.0, 300.0, 0.0, 10.0, 30.0, 3e-3, 1e-3, 150.0, 2000.0, true};
// A tactical unit whose drift is a rate random walk, large enough to matter.
constexpr Grade kTacticalRw{"tactical-rw", 0.05, 0.0, 1.0, 2.0, 0.5, 1.0, 3e-4, 5e-5, 50.0, 300.0, true};

struct Log {
  std::vector<ImuSample> samples;
  std::vector<double> table_deg;
  std::vector<double> drift_x, drift_y, drift_z;  // m(t) per sample, rad/s
  Eigen::Vector3d bias_radps;                     // constant + turn-on
  Eigen::Vector3d jump_radps = Eigen::Vector3d::Zero();
  double lat = 0.0;
  double yaw0 = 0.0;   // heading of body x in the first period
  double turn0 = 0.0;  // yaw change over the first turn
};

double yaw_of(const Eigen::Matrix3d& C_n_b) { return std::atan2(C_n_b(1, 0), C_n_b(0, 0)); }

struct LogSpec {
  double lat, heading, hold_s, rate_hz = 10.0;
  std::vector<double> turns;  // rad, about the table axis
  Eigen::Vector2d base_tilt;  // rad, table axis tilt
  Eigen::Vector3d mount;      // rad, IMU on the plate
  bool jump = false;          // a 6 deg/h bias jump in a random direction at the first turn
};

Log simulate(const Grade& g, const LogSpec& spec, std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  Log log;
  log.lat = spec.lat;
  const double dt = 1.0 / spec.rate_hz, turn_s = 12.0;
  // Timeline: hold, (turn, hold)...
  std::vector<double> seg_t{0.0}, seg_angle{0.0};
  double t_end = spec.hold_s;
  for (double a : spec.turns) {
    seg_t.push_back(t_end);
    seg_angle.push_back(a);
    t_end += turn_s + spec.hold_s;
  }
  const auto table_angle = [&](double t) {
    double th = 0.0;
    for (size_t i = 1; i < seg_t.size(); ++i) {
      const double x = std::clamp((t - seg_t[i]) / turn_s, 0.0, 1.0);
      th += seg_angle[i] * (x - std::sin(2.0 * kPi * x) / (2.0 * kPi));
    }
    return th;
  };
  const Eigen::Matrix3d R_base = axis_angle(Eigen::Vector3d::UnitX(), spec.base_tilt.x()) *
                                 axis_angle(Eigen::Vector3d::UnitY(), spec.base_tilt.y());
  const Eigen::Vector3d axis_n = R_base * Eigen::Vector3d::UnitZ();  // the table axis, about down
  const Eigen::Matrix3d R_mount = axis_angle(Eigen::Vector3d::UnitZ(), spec.mount.z()) *
                                  axis_angle(Eigen::Vector3d::UnitY(), spec.mount.y()) *
                                  axis_angle(Eigen::Vector3d::UnitX(), spec.mount.x());
  const Eigen::Matrix3d C0 = R_base * axis_angle(Eigen::Vector3d::UnitZ(), spec.heading) * R_mount;
  const auto C_n_b = [&](double t) -> Eigen::Matrix3d { return axis_angle(axis_n, table_angle(t)) * C0; };
  log.yaw0 = yaw_of(C_n_b(0.0));
  log.turn0 = std::remainder(yaw_of(C_n_b(spec.hold_s + turn_s + 1.0)) - log.yaw0, 2.0 * kPi);
  if (std::abs(log.turn0 - spec.turns[0]) > kPi) log.turn0 += std::copysign(2.0 * kPi, spec.turns[0]);
  const Eigen::Vector3d w_ie_n(kOmega * std::cos(spec.lat), 0.0, -kOmega * std::sin(spec.lat));
  const Eigen::Vector3d g_n(0.0, 0.0, gravity(spec.lat));
  const Eigen::Vector3d axis_b = C0.transpose() * axis_n;  // fixed in the body: the turn's own axis
  Eigen::Matrix3d M;
  M << g.scale_sigma * n01(rng), g.misalign, -0.5 * g.misalign, -0.8 * g.misalign, g.scale_sigma * n01(rng),
      0.3 * g.misalign, 0.6 * g.misalign, -0.2 * g.misalign, g.scale_sigma * n01(rng);
  const Eigen::Matrix3d Ma = 2.0 * M;
  for (int i = 0; i < 3; ++i)
    log.bias_radps[i] = (g.constant_degph * (i == 1 ? -0.7 : 1.0) + g.turn_on_degph * n01(rng)) * kDegph;
  Eigen::Vector3d ba;
  for (int i = 0; i < 3; ++i) ba[i] = g.accel_bias_ug * 1e-6 * 9.80665 * n01(rng);
  // The encoder's accuracy: a cyclic error of the angle, e(theta) = sum of
  // first and second harmonics with coefficients N(0, (kEncoder/2)^2), so
  // the error of a turn (a difference of two readings 90-180 deg apart) has a
  // sigma of about kEncoder, the accuracy the estimator is told.
  double enc[4];
  for (double& c : enc) c = 0.5 * kEncoderDeg * n01(rng);
  const auto encoder_error_deg = [&](double th) {
    return enc[0] * std::sin(th) + enc[1] * std::cos(th) + enc[2] * std::sin(2 * th) + enc[3] * std::cos(2 * th);
  };
  if (spec.jump) {
    Eigen::Vector3d d(n01(rng), n01(rng), n01(rng));
    log.jump_radps = 6.0 * kDegph * d.normalized();
  }
  const double N = g.white_degpsqrth * kDeg / 60.0, Na = g.accel_white_ug * 1e-6 * 9.80665;
  const double gm_s = g.gm_sigma_degph * kDegph, K = g.rrw_degphpsqrth * kDegph / 60.0;
  const double phi = std::exp(-dt / g.gm_tau_s);
  Eigen::Vector3d gm(gm_s * n01(rng), gm_s * n01(rng), gm_s * n01(rng)), rw = Eigen::Vector3d::Zero();
  const size_t n = static_cast<size_t>(t_end / dt);
  log.samples.reserve(n);
  double th_prev = table_angle(0.0);
  for (size_t k = 1; k <= n; ++k) {
    const double t = static_cast<double>(k) * dt;
    const double th = table_angle(t);
    const Eigen::Matrix3d C_mid = C_n_b(t - 0.5 * dt);
    // The mean rate over (t - dt, t]: the turn about its fixed axis and the earth's rate.
    const Eigen::Vector3d w_true = axis_b * (th - th_prev) / dt + C_mid.transpose() * w_ie_n;
    th_prev = th;
    for (int i = 0; i < 3; ++i) {
      gm[i] = phi * gm[i] + gm_s * std::sqrt(1.0 - phi * phi) * n01(rng);
      rw[i] += K * std::sqrt(dt) * n01(rng);
    }
    const Eigen::Vector3d m = gm + rw;
    const bool after_jump = t > spec.hold_s + 0.5 * turn_s;
    ImuSample s;
    s.t_s = t;
    s.omega_b_radps = (Eigen::Matrix3d::Identity() + M) * w_true + log.bias_radps + m +
                      (after_jump ? log.jump_radps : Eigen::Vector3d::Zero());
    s.f_b_mps2 = (Eigen::Matrix3d::Identity() + Ma) * (-(C_n_b(t).transpose() * g_n)) + ba;
    for (int i = 0; i < 3; ++i) {
      s.omega_b_radps[i] += N / std::sqrt(dt) * n01(rng);
      s.f_b_mps2[i] += Na / std::sqrt(dt) * n01(rng);
    }
    log.samples.push_back(s);
    log.drift_x.push_back(m.x());
    log.drift_y.push_back(m.y());
    log.drift_z.push_back(m.z());
    // The encoder: its cyclic error, 0.0003 deg of noise, 0.0001 deg steps.
    log.table_deg.push_back(std::round((th / kDeg + encoder_error_deg(th) + 0.0003 * n01(rng)) / 1e-4) * 1e-4);
  }
  return log;
}

RotationOptions options_for(const Grade& g, double lat) {
  RotationOptions o;
  o.lat_rad = lat;
  o.scale_factor_sigma = g.scale_sigma;
  o.table_sigma_rad = kEncoderDeg * kDeg;
  if (g.give_drift) {
    if (g.gm_sigma_degph > 0) {
      o.noise.gm_sigma_radps.setConstant(g.gm_sigma_degph * kDegph);
      o.noise.gm_tau_s.setConstant(g.gm_tau_s);
    }
    if (g.rrw_degphpsqrth > 0) o.noise.rate_random_walk_radpsps.setConstant(g.rrw_degphpsqrth * kDegph / 60.0);
  }
  return o;
}

// The exact binomial band [lo, hi] holding n * p with probability 1 - 2 tail.
std::pair<int, int> binomial_band(int n, double p, double tail) {
  std::vector<double> pmf(static_cast<size_t>(n) + 1);
  for (int k = 0; k <= n; ++k) {
    pmf[static_cast<size_t>(k)] = std::exp(std::lgamma(n + 1.0) - std::lgamma(k + 1.0) - std::lgamma(n - k + 1.0) +
                                           k * std::log(p) + (n - k) * std::log1p(-p));
  }
  int lo = 0, hi = n;
  double c = 0.0;
  while (lo < n && c + pmf[static_cast<size_t>(lo)] <= tail) c += pmf[static_cast<size_t>(lo++)];
  c = 0.0;
  while (hi > 0 && c + pmf[static_cast<size_t>(hi)] <= tail) c += pmf[static_cast<size_t>(hi--)];
  return {lo, hi};
}

LogSpec random_spec(std::mt19937_64& rng, bool four_position) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  LogSpec spec;
  spec.lat = (20.0 + 40.0 * u(rng)) * kDeg * (u(rng) < 0.5 ? -1.0 : 1.0);
  spec.heading = 360.0 * u(rng) * kDeg;
  spec.hold_s = 180.0;
  if (four_position) {
    spec.hold_s = 120.0;
    spec.turns = {90.0 * kDeg, 90.0 * kDeg, 90.0 * kDeg};
  } else {
    spec.turns = {(90.0 + 90.0 * u(rng)) * kDeg * (u(rng) < 0.5 ? -1.0 : 1.0)};
  }
  spec.base_tilt = Eigen::Vector2d(0.3 * (u(rng) - 0.5), 0.3 * (u(rng) - 0.5)) * kDeg;
  spec.mount = Eigen::Vector3d(0.6 * (u(rng) - 0.5), 0.6 * (u(rng) - 0.5), 0.2 * (u(rng) - 0.5)) * kDeg;
  return spec;
}

struct Tally {
  int runs = 0, false_alarms = 0;
  testutil::SigmaTally est[5];  // bias x, y, z, azimuth, turn
};

// One run: the estimate against the truth, normalised by its sigma.
void score(const Log& log, const RotationResult& r, Tally& t) {
  // The truth bias: constant + turn-on + the drift averaged over the periods the estimator used, by length.
  Eigen::Vector3d mean_drift = Eigen::Vector3d::Zero();
  double T = 0.0;
  for (const RotationPeriod& p : r.periods) {
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (size_t k = p.interval.begin; k < p.interval.end; ++k)
      m += Eigen::Vector3d(log.drift_x[k], log.drift_y[k], log.drift_z[k]);
    const double Tk = p.interval.duration_s();
    mean_drift += m / static_cast<double>(p.interval.size()) * Tk;
    T += Tk;
  }
  const Eigen::Vector3d b = log.bias_radps + mean_drift / T;
  const RotationEstimate& e = r.least_squares;
  double err[5], sig[5];
  for (int i = 0; i < 3; ++i) err[i] = e.gyro_bias_radps[i] - b[i], sig[i] = e.sigma_gyro_bias_radps[i];
  err[3] = std::remainder(e.azimuth_rad - log.yaw0, 2.0 * kPi), sig[3] = e.sigma_azimuth_rad;
  err[4] = e.rotation_rad - log.turn0, sig[4] = e.sigma_rotation_rad;
  for (int i = 0; i < 5; ++i) t.est[i].add(err[i], sig[i]);
  t.runs++;
  t.false_alarms += r.test.usable ? 0 : 1;
}

Tally run_grade(const Grade& g, int runs, uint64_t seed) {
  std::mt19937_64 rng(testutil::mc_seed(seed));
  Tally t;
  for (int k = 0; k < runs; ++k) {
    const bool four = k % 4 == 3;  // a quarter four-position logs
    const bool table = k % 8 < 4;  // half with the encoder's angle, four-position logs too
    const LogSpec spec = random_spec(rng, four);
    const Log log = simulate(g, spec, rng);
    const RotationOptions o = options_for(g, spec.lat);
    const auto r =
        rotation_method(log.samples, o, table ? std::span<const double>(log.table_deg) : std::span<const double>());
    EXPECT_TRUE(r) << g.name << " run " << k << ": " << r.error().message;
    if (!r) continue;
    EXPECT_EQ(r->periods.size(), spec.turns.size() + 1) << g.name << " run " << k;
    score(log, *r, t);
    if (std::getenv("RB_MC_DEBUG")) {
      std::printf("dbg table %d four %d turn err %.5f deg sigma %.5f deg s %.1f ppm +- %.1f\n", table, four,
                  (r->least_squares.rotation_rad - log.turn0) / kDeg, r->least_squares.sigma_rotation_rad / kDeg,
                  r->scale_factor_error * 1e6, r->sigma_scale_factor_error * 1e6);
    }
  }
  return t;
}

void expect_calibrated(const Grade& g, const Tally& t) {
  const char* what[] = {"bias x", "bias y", "bias z", "azimuth", "turn"};
  const double unit[] = {kDegph, kDegph, kDegph, kDeg, kDeg};
  const char* uname[] = {"deg/h", "deg/h", "deg/h", "deg", "deg"};
  for (int i = 0; i < 5; ++i) {
    const std::string name = std::string("rotation MC ") + g.name + " " + what[i];
    testutil::print_tally(name, t.est[i], unit[i], uname[i]);
    testutil::expect_ratio_in_band(name, t.est[i]);
    // Each run's error over its own sigma too: the sigmas spread with the heading and the turn.
    EXPECT_GT(t.est[i].rms_z(), 0.8) << name;
    EXPECT_LT(t.est[i].rms_z(), 1.25) << name;
  }
  const auto [lo, hi] = binomial_band(t.runs, 0.01, 0.001);
  std::printf("rotation MC %-11s false alarms %d of %d (band %d..%d at 1 %%)\n", g.name, t.false_alarms, t.runs, lo,
              hi);
  EXPECT_GE(t.false_alarms, lo) << g.name;
  EXPECT_LE(t.false_alarms, hi) << g.name;
}

TEST(RotationMonteCarlo, NavigationGradeCalibratedFromTheData) {
  const Tally t = run_grade(kNav, 200, 11);
  expect_calibrated(kNav, t);
}

TEST(RotationMonteCarlo, TacticalGradeCalibratedFromTheData) {
  const Tally t = run_grade(kTactical, 200, 12);
  expect_calibrated(kTactical, t);
}

TEST(RotationMonteCarlo, MemsCalibratedWithItsDriftFigures) {
  const Tally t = run_grade(kMems, 200, 13);
  expect_calibrated(kMems, t);
}

TEST(RotationMonteCarlo, RateRandomWalkDriftCalibratedWithItsFigure) {
  const Tally t = run_grade(kTacticalRw, 200, 14);
  expect_calibrated(kTacticalRw, t);
}

// White noise alone (no drift, no scale or misalignment error), two-period
// logs: the least squares' azimuth is at the white-noise floor of
// docs/estimation.md, N sqrt(1/T1 + 1/T2) / (2 |sin(a/2)| Omega cos L), each
// log's floor computed here from the true noise, turn and latitude; its
// sigma matches its error; the paper's closed form, which spends part of the
// data on the turn angle (ill-conditioned as the turn nears 180 deg), is
// less accurate: its figure is printed for docs/estimation.md.
constexpr Grade kWhiteOnly{"white-only", 0.05, 0.0, 1.0, 0.0, 0.5, 1.0, 1e-6, 0.0, 50.0, 300.0, false};

TEST(RotationMonteCarlo, WhiteNoiseAloneTheAzimuthReachesItsFloor) {
  std::mt19937_64 rng(testutil::mc_seed(15));
  testutil::SigmaTally ls_vs_floor, ls_vs_sigma, cf_vs_floor;
  const double N = kWhiteOnly.white_degpsqrth * kDeg / 60.0;
  for (int k = 0; k < 200; ++k) {
    const LogSpec spec = random_spec(rng, false);
    const Log log = simulate(kWhiteOnly, spec, rng);
    const auto r = rotation_method(log.samples, options_for(kWhiteOnly, spec.lat));
    ASSERT_TRUE(r) << "run " << k << ": " << r.error().message;
    const double floor = N * std::sqrt(1.0 / r->before.duration_s() + 1.0 / r->after.duration_s()) /
                         (2.0 * std::abs(std::sin(0.5 * log.turn0)) * kOmega * std::cos(spec.lat));
    const double e_ls = std::remainder(r->least_squares.azimuth_rad - log.yaw0, 2.0 * kPi);
    ls_vs_floor.add(e_ls, floor);
    ls_vs_sigma.add(e_ls, r->least_squares.sigma_azimuth_rad);
    cf_vs_floor.add(std::remainder(r->closed_form.azimuth_rad - log.yaw0, 2.0 * kPi), floor);
  }
  testutil::print_tally("azimuth (LS) against the floor", ls_vs_floor, kDeg, "deg");
  testutil::print_tally("azimuth (LS) against its sigma", ls_vs_sigma, kDeg, "deg");
  testutil::print_tally("azimuth (closed form) vs floor", cf_vs_floor, kDeg, "deg");
  testutil::expect_ratio_in_band("LS azimuth at the floor", ls_vs_floor);
  testutil::expect_ratio_in_band("LS azimuth sigma", ls_vs_sigma);
  EXPECT_LT(ls_vs_floor.rms_error(), cf_vs_floor.rms_error());
}

// A 6 deg/h jump of the gyro bias in a random direction between the two
// periods: caught at least 90 % of the time on navigation and tactical units.
void expect_power(const Grade& g, int runs, uint64_t seed) {
  std::mt19937_64 rng(seed);
  int caught = 0, done = 0;
  for (int k = 0; k < runs; ++k) {
    LogSpec spec = random_spec(rng, false);
    spec.jump = true;
    const Log log = simulate(g, spec, rng);
    const auto r = rotation_method(log.samples, options_for(g, spec.lat),
                                   k % 2 == 0 ? std::span<const double>(log.table_deg) : std::span<const double>());
    if (!r) continue;  // a jump can make the log unreadable; that is caught too, but counted apart
    ++done;
    caught += r->test.usable ? 0 : 1;
  }
  std::printf("rotation MC %-11s 6 deg/h jump caught %d of %d\n", g.name, caught, done);
  EXPECT_EQ(done, runs);
  EXPECT_GE(caught, static_cast<int>(std::ceil(0.9 * runs))) << g.name;
}

TEST(RotationMonteCarlo, NavigationGradeCatchesABiasJump) { expect_power(kNav, 100, 21); }
TEST(RotationMonteCarlo, TacticalGradeCatchesABiasJump) { expect_power(kTactical, 100, 22); }

}  // namespace
}  // namespace ratebench::estimation
