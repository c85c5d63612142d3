// Fine alignment against an independent simulator written out in this file
// (earth rate, gravity, rotation, the sensor errors; nothing from core/earth.h
// or the simulated lab): Monte Carlo on the default path (noise estimated from
// the data, adaptation on, default priors, turn-on biases drawn at them,
// Gauss-Markov drift and misalignment in the truth), the floors of
// docs/estimation.md, the disturbed base, the correlated-noise smoother on a
// one-axis analogue and the stability of the error dynamics.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>

#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/correlated_smoother.h"
#include "ratebench/estimation/fine_alignment.h"
#include "ratebench/testutil/monte_carlo.h"

namespace ratebench::estimation {
namespace {

using units::deg_to_rad;
using units::degph_to_radps;
using units::rad_to_deg;

// ------------------------------------------------------------- the physics
constexpr double kOmegaIe = 7.2921150e-5;  // rad/s, the earth's rotation (IERS)
constexpr double kPi = 3.14159265358979323846;

// Normal gravity on the ellipsoid (Somigliana, WGS-84 constants), m/s^2.
double gravity(double lat) {
  const double s2 = std::sin(lat) * std::sin(lat);
  return 9.7803253359 * (1.0 + 0.00193185265241 * s2) / std::sqrt(1.0 - 0.00669437999013 * s2);
}
// The earth rate in NED at latitude lat.
Eigen::Vector3d earth_rate_ned(double lat) { return {kOmegaIe * std::cos(lat), 0.0, -kOmegaIe * std::sin(lat)}; }

Eigen::Matrix3d rotation(const Eigen::Vector3d& phi) {
  const double a = phi.norm();
  return a > 0.0 ? Eigen::AngleAxisd(a, phi / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
}
Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

struct Triad {  // one triad's errors: read = (I + M) true + b + m + white
  double turn_on_sigma = 0, gm_sigma = 0, gm_tau_s = 1, white = 0, misalignment_sigma = 0;
};
struct Truth {
  Eigen::Vector3d b_g, b_a;            // turn-on biases drawn
  Eigen::Matrix3d M_g, M_a;            // scale and misalignment drawn
  Eigen::Vector3d mean_f_b_noiseless;  // the accelerometer mean without white noise
  Eigen::Matrix3d C_n_b_start, C_n_b_end;
  Eigen::Vector3d m_g_end;  // the gyros' Gauss-Markov drift at the last sample
};

// Sway: each body axis turns by a_i sin(2 pi f_i t + p_i); vibration: a
// linear acceleration a_v sin(2 pi f_v t) along each NED axis.
struct Motion {
  Eigen::Vector3d sway_amp_rad = Eigen::Vector3d::Zero(), sway_hz = Eigen::Vector3d::Ones(),
                  sway_phase = Eigen::Vector3d::Zero();
  double vib_mps2 = 0.0, vib_hz = 7.0;
};

// The IMU's readings over T at rate_hz, sitting at C0 (then swaying).
std::vector<ImuSample> simulate(const Eigen::Matrix3d& C0, double lat, double T, double rate_hz, const Triad& gyro,
                                const Triad& accel, const Motion& mo, uint64_t seed, Truth* truth) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const auto draw3 = [&](double s) { return Eigen::Vector3d(s * n01(rng), s * n01(rng), s * n01(rng)); };
  const auto draw33 = [&](double s) {
    Eigen::Matrix3d M;
    for (int i = 0; i < 9; ++i) M(i / 3, i % 3) = s * n01(rng);
    return M;
  };
  truth->b_g = draw3(gyro.turn_on_sigma);
  truth->b_a = draw3(accel.turn_on_sigma);
  truth->M_g = draw33(gyro.misalignment_sigma);
  truth->M_a = draw33(accel.misalignment_sigma);
  Eigen::Vector3d m_g = draw3(gyro.gm_sigma), m_a = draw3(accel.gm_sigma);
  const double dt = 1.0 / rate_hz, g = gravity(lat);
  const Eigen::Vector3d w_ie = earth_rate_ned(lat), g_n(0.0, 0.0, g);
  const auto C_n_b = [&](double t) {
    Eigen::Vector3d th;
    for (int i = 0; i < 3; ++i) th[i] = mo.sway_amp_rad[i] * std::sin(2 * kPi * mo.sway_hz[i] * t + mo.sway_phase[i]);
    return Eigen::Matrix3d(C0 * rotation(th));
  };
  // NED turns with the earth: C_i_n(t) = exp([w_ie x] t), so C_i_b = C_i_n C_n_b.
  const auto C_i_b = [&](double t) { return Eigen::Matrix3d(rotation(w_ie * t) * C_n_b(t)); };
  const double ag = std::exp(-dt / gyro.gm_tau_s), aa = std::exp(-dt / accel.gm_tau_s);
  const size_t n = static_cast<size_t>(std::llround(T * rate_hz)) + 1;
  std::vector<ImuSample> out(n);
  Eigen::Matrix3d Cprev = C_i_b(-dt);
  truth->mean_f_b_noiseless.setZero();
  for (size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * dt;
    const Eigen::Matrix3d Ck = C_i_b(t);
    // The mean rate over the sample interval: the rotation it makes, over dt.
    const Eigen::Vector3d w_b = rotation_vector(Cprev.transpose() * Ck) / dt;
    Cprev = Ck;
    const Eigen::Matrix3d Cnb = C_n_b(t);
    const double wv = 2 * kPi * mo.vib_hz;
    const Eigen::Vector3d a_n = Eigen::Vector3d::Constant(mo.vib_mps2 * std::sin(wv * t));
    const Eigen::Vector3d f_b = Cnb.transpose() * (a_n - g_n);
    m_g = ag * m_g + draw3(gyro.gm_sigma * std::sqrt(1.0 - ag * ag));
    m_a = aa * m_a + draw3(accel.gm_sigma * std::sqrt(1.0 - aa * aa));
    const Eigen::Vector3d f_clean = (Eigen::Matrix3d::Identity() + truth->M_a) * f_b + truth->b_a + m_a;
    truth->mean_f_b_noiseless += f_clean / static_cast<double>(n);
    out[k].t_s = t;
    out[k].omega_b_radps =
        (Eigen::Matrix3d::Identity() + truth->M_g) * w_b + truth->b_g + m_g + draw3(gyro.white / std::sqrt(dt));
    out[k].f_b_mps2 = f_clean + draw3(accel.white / std::sqrt(dt));
  }
  truth->C_n_b_start = C_n_b(0.0);
  truth->C_n_b_end = C_n_b(static_cast<double>(n - 1) * dt);
  truth->m_g_end = m_g;
  return out;
}

// Roll and pitch of the direction of a specific force (it reads -g along body down).
std::pair<double, double> level_of(const Eigen::Vector3d& f) {
  return {std::atan2(-f.y(), -f.z()), std::atan2(f.x(), std::hypot(f.y(), f.z()))};
}

// A tactical unit at the filter's default priors (1 deg/h, 300 ug turn-on;
// 0.05 deg/h and 20 ug Gauss-Markov at 750 s and 300 s), 0.05 deg/rt-h,
// 50 ug/rt-Hz, 50 urad of misalignment.
Triad tactical_gyro() { return {degph_to_radps(1.0), degph_to_radps(0.05), 750.0, deg_to_rad(0.05) / 60.0, 5e-5}; }
Triad tactical_accel() {
  return {units::ug_to_mps2(300.0), units::ug_to_mps2(20.0), 300.0, units::ug_to_mps2(50.0), 5e-5};
}

using testutil::SigmaTally;
void expect_calibrated(const char* what, const SigmaTally& r, double hi = 1.25) {
  testutil::print_tally(std::string("  ") + what, r, deg_to_rad(1.0), "deg");
  testutil::expect_ratio_in_band(what, r, 0.8, hi);
}

struct McCase {
  double lat_deg, T_s, rate_hz;
  Triad gyro, accel;
  Motion motion;
  bool given_bias = false;  // the rotation method's biases, sigma given_sigma
  double given_sigma_degph = 0.0;
  AlignBase base = AlignBase::kAuto;
  AlignBase expect_base = AlignBase::kStatic;
  bool priors_from_truth = false;  // a grade whose priors are not the defaults (navigation)
};

struct McResult {
  SigmaTally roll_data, pitch_data, roll_body, pitch_body, yaw;
  // The gyro bias the filter ends with (turn-on + drift at the last sample,
  // body axes), and the smoother's attitude at its first step.
  SigmaTally bias[3], roll_start, pitch_start, yaw_start;
  double floor_tilt = 0, floor_yaw = 0;
  std::string limited_by;
};

// On a still base: the gyro biases the filter ends with and the smoother's
// azimuth at its first step (the first after leveling), each against its
// sigma; with tilt_too (no accelerometer drift, so one gravity direction
// over the record) the smoothed tilt there against the gravity direction.
void expect_bias_and_start_calibrated(const McResult& r, bool tilt_too) {
  for (int i = 0; i < 3; ++i) {
    const std::string what = std::string("  gyro bias ") + "xyz"[i];
    testutil::print_tally(what, r.bias[i], degph_to_radps(1.0), "deg/h");
    testutil::expect_ratio_in_band(what, r.bias[i]);
  }
  expect_calibrated("smoothed yaw at the start", r.yaw_start);
  if (tilt_too) {
    expect_calibrated("smoothed roll at the start (gravity direction)", r.roll_start);
    expect_calibrated("smoothed pitch at the start (gravity direction)", r.pitch_start);
  }
}

McResult monte_carlo(const McCase& c, int runs, uint64_t seed0) {
  McResult r;
  const double lat = deg_to_rad(c.lat_deg);
  std::mt19937_64 hrng(testutil::mc_seed(seed0));
  std::uniform_real_distribution<double> head(0.0, 2 * kPi), tilt(-0.01, 0.01);
  std::normal_distribution<double> n01(0.0, 1.0);
  for (int k = 0; k < runs; ++k) {
    const EulerZyx e0{tilt(hrng), tilt(hrng), head(hrng)};
    Truth tr;
    const auto s = simulate(dcm_from_euler(e0), lat, c.T_s, c.rate_hz, c.gyro, c.accel, c.motion,
                            testutil::mc_seed(seed0) * 1000 + static_cast<uint64_t>(k), &tr);
    FineAlignmentOptions o;  // the defaults: noise from the data, adaptive, default priors
    o.lat_rad = lat;
    o.g_mps2 = gravity(lat);
    o.base = c.base;
    if (c.priors_from_truth) {
      o.gyro_bias_sigma_radps = c.gyro.turn_on_sigma;
      o.gyro_gm_sigma_radps = c.gyro.gm_sigma;
      o.gyro_gm_tau_s = c.gyro.gm_tau_s;
      o.accel_bias_sigma_mps2 = c.accel.turn_on_sigma;
      o.accel_gm_sigma_mps2 = c.accel.gm_sigma;
      o.accel_gm_tau_s = c.accel.gm_tau_s;
    }
    if (c.given_bias) {
      const double sg = degph_to_radps(c.given_sigma_degph);
      // What a rotation method with that sigma hands over: the truth plus its error.
      o.gyro_bias_given_radps = tr.b_g + Eigen::Vector3d(sg * n01(hrng), sg * n01(hrng), sg * n01(hrng));
      o.gyro_bias_given_sigma_radps.setConstant(sg);
    }
    const auto a = fine_align(s, o);
    EXPECT_TRUE(a) << a.error().message;
    if (!a) return r;
    EXPECT_EQ(a->base, c.expect_base);
    const EulerZyx et = euler_from_dcm(tr.C_n_b_end);
    // The gravity direction the accelerometers saw (the truth's mean specific
    // force without white noise), through the truth's attitude: the apparent tilt.
    const auto [ar, ap] = level_of(tr.mean_f_b_noiseless);
    const auto [br, bp] = level_of(tr.C_n_b_end.transpose() * Eigen::Vector3d(0, 0, -1));
    r.roll_data.add(a->euler.roll_rad - et.roll_rad - (ar - br), a->sigma_rad.x());
    r.pitch_data.add(a->euler.pitch_rad - et.pitch_rad - (ap - bp), a->sigma_rad.y());
    r.roll_body.add(a->euler.roll_rad - et.roll_rad, a->sigma_tilt_bias_limited_rad.x());
    r.pitch_body.add(a->euler.pitch_rad - et.pitch_rad, a->sigma_tilt_bias_limited_rad.y());
    r.yaw.add(wrap_pi(a->euler.yaw_rad - et.yaw_rad), a->sigma_rad.z());
    for (int i = 0; i < 3; ++i) {
      // The misalignment's share of the earth rate reads as bias too (M_g C_b_n w_ie).
      const Eigen::Vector3d w_b = tr.C_n_b_end.transpose() * earth_rate_ned(lat);
      const double b_true = tr.b_g[i] + tr.m_g_end[i] + (tr.M_g * w_b)[i];
      r.bias[i].add(a->gyro_bias_radps[i] - b_true, a->sigma_gyro_bias_radps[i]);
    }
    const EulerZyx es = euler_from_dcm(tr.C_n_b_start);
    // The smoothed tilt's sigma is the gravity direction's, as the final one's.
    r.roll_start.add(a->initial_smoothed.roll_rad - es.roll_rad - (ar - br), a->sigma_initial_smoothed_rad.x());
    r.pitch_start.add(a->initial_smoothed.pitch_rad - es.pitch_rad - (ap - bp), a->sigma_initial_smoothed_rad.y());
    r.yaw_start.add(wrap_pi(a->initial_smoothed.yaw_rad - es.yaw_rad), a->sigma_initial_smoothed_rad.z());
    r.floor_tilt = a->tilt_floor_rad;
    r.floor_yaw = a->yaw_floor_rad;
    r.limited_by = a->yaw_limited_by;
  }
  return r;
}

TEST(FineAlignment, MonteCarloDefaultPathTactical) {
  // Everything at the defaults; the truth has turn-on biases at the default
  // priors, Gauss-Markov drift and misalignment. Yaw is limited by the gyro
  // bias prior (1 deg/h at 48 deg: 5.7 deg) and says so; tilt is the gravity
  // direction to its data-limited sigma, the body's tilt to the
  // bias-limited one.
  McCase c{47.92, 150.0, 50.0, tactical_gyro(), tactical_accel(), {}};
  c.accel.gm_sigma = 0.0;  // the data-limited tilt is against the mean gravity direction (no accel drift)
  const McResult r = monte_carlo(c, 100, 11);
  std::printf("fine alignment MC, tactical, default path, 150 s at 47.92 deg (floors: tilt %.6f deg, yaw %.3f deg):\n",
              rad_to_deg(r.floor_tilt), rad_to_deg(r.floor_yaw));
  expect_calibrated("roll vs the gravity direction (data-limited)", r.roll_data);
  expect_calibrated("pitch vs the gravity direction (data-limited)", r.pitch_data);
  expect_calibrated("roll of the body (bias-limited)", r.roll_body);
  expect_calibrated("pitch of the body (bias-limited)", r.pitch_body);
  expect_calibrated("yaw (gyro-bias-limited)", r.yaw);
  EXPECT_EQ(r.limited_by, "gyro_bias_prior");
  expect_bias_and_start_calibrated(r, true);
  // Data-limited tilt at its floor VRW / (g sqrt(T)).
  EXPECT_LT(r.roll_data.rms_error(), 1.25 * r.floor_tilt);
  EXPECT_LT(r.pitch_data.rms_error(), 1.25 * r.floor_tilt);
}

TEST(FineAlignment, MonteCarloWithAccelDriftBodyTiltStillCalibrated) {
  McCase c{-33.0, 150.0, 50.0, tactical_gyro(), tactical_accel(), {}};
  const McResult r = monte_carlo(c, 100, 12);
  std::printf("fine alignment MC, tactical with accelerometer drift, 150 s at -33 deg:\n");
  expect_bias_and_start_calibrated(r, false);
  expect_calibrated("roll of the body (bias-limited)", r.roll_body);
  expect_calibrated("pitch of the body (bias-limited)", r.pitch_body);
  expect_calibrated("yaw (gyro-bias-limited)", r.yaw);
}

TEST(FineAlignment, MonteCarloGivenRotationBiasesReachTheWhiteNoiseFloor) {
  // Biases from a rotation method with 0.05 deg/h sigma (the paper's chain):
  // yaw is then data-limited, at N / (sqrt(T) omega_ie cos L).
  McCase c{47.92, 300.0, 50.0, tactical_gyro(), tactical_accel(), {}, true, 0.05};
  const McResult r = monte_carlo(c, 100, 13);
  const double lat = deg_to_rad(47.92);
  const double floor = c.gyro.white / (std::sqrt(300.0) * kOmegaIe * std::cos(lat));
  std::printf("fine alignment MC, rotation-method biases (0.05 deg/h) given, 300 s: white-noise floor %.3f deg\n",
              rad_to_deg(floor));
  expect_calibrated("yaw (data-limited)", r.yaw);
  expect_bias_and_start_calibrated(r, false);
  EXPECT_EQ(r.limited_by, "data");
  // At the floor with the given biases' share: sqrt(floor^2 + (0.05 deg/h / W)^2) and the drift.
  const double bias_part = degph_to_radps(0.05) / (kOmegaIe * std::cos(lat));
  EXPECT_LT(r.yaw.rms_error(), 1.25 * std::hypot(floor, bias_part));
}

TEST(FineAlignment, MonteCarloSwayingBase) {
  // Sway of 2-4 deg at 0.2-2 Hz on all three axes plus 0.05 m/s^2 of
  // vibration at 7 Hz, tactical noise at the default priors; the base is
  // detected as disturbed. Yaw within its sigma.
  Motion mo;
  mo.sway_amp_rad = {deg_to_rad(3.0), deg_to_rad(2.0), deg_to_rad(4.0)};
  mo.sway_hz = {0.7, 0.23, 1.9};
  mo.sway_phase = {0.3, 1.1, 2.0};
  mo.vib_mps2 = 0.05;
  McCase c{47.92, 240.0, 100.0, tactical_gyro(), tactical_accel(), mo};
  c.expect_base = AlignBase::kDisturbed;
  const McResult r = monte_carlo(c, 100, 14);
  std::printf("fine alignment MC, swaying base (3/2/4 deg at 0.7/0.23/1.9 Hz + vibration), tactical, 240 s:\n");
  expect_calibrated("yaw", r.yaw);
  expect_calibrated("roll of the body (bias-limited)", r.roll_body);
}

TEST(FineAlignment, MonteCarloSwayingBaseNavGradeWithGivenBiases) {
  // A navigation-grade unit (0.002 deg/rt-h) with biases known to 0.003 deg/h:
  // on the swaying base yaw is data-limited, tenths of a degree.
  Motion mo;
  mo.sway_amp_rad = {deg_to_rad(2.0), deg_to_rad(3.0), deg_to_rad(1.0)};
  mo.sway_hz = {0.4, 1.3, 0.2};
  mo.vib_mps2 = 0.05;
  const Triad gyro{degph_to_radps(0.003), degph_to_radps(0.001), 3600.0, deg_to_rad(0.002) / 60.0, 2e-6};
  const Triad accel{units::ug_to_mps2(25.0), units::ug_to_mps2(5.0), 3600.0, units::ug_to_mps2(10.0), 5e-6};
  McCase c{47.92, 240.0, 100.0, gyro, accel, mo, true, 0.003};
  c.expect_base = AlignBase::kDisturbed;
  c.priors_from_truth = true;
  const McResult r = monte_carlo(c, 100, 15);
  std::printf("fine alignment MC, swaying base, navigation grade, biases given to 0.003 deg/h, 240 s:\n");
  expect_calibrated("yaw", r.yaw);
  EXPECT_LT(rad_to_deg(r.yaw.rms_error()), 0.5);
}

TEST(FineAlignment, TiltIsTheGravityDirectionNotMovedByTheBiasPrior) {
  // A 1 mg accelerometer bias on y (0.057 deg of tilt): the filter's roll is
  // the direction of the mean specific force, within its data-limited sigma,
  // and the body tilt's uncertainty is reported apart.
  Triad gyro = tactical_gyro(), accel = tactical_accel();
  gyro.turn_on_sigma = accel.turn_on_sigma = accel.gm_sigma = 0.0;
  Truth tr;
  const double lat = deg_to_rad(47.92);
  auto s = simulate(dcm_from_euler({0.002, -0.003, 1.0}), lat, 300.0, 50.0, gyro, accel, {}, 7, &tr);
  for (auto& x : s) x.f_b_mps2.y() += units::ug_to_mps2(1000.0);
  Eigen::Vector3d mean_f = Eigen::Vector3d::Zero();
  for (const auto& x : s) mean_f += x.f_b_mps2 / static_cast<double>(s.size());
  FineAlignmentOptions o;
  o.lat_rad = lat;
  o.g_mps2 = gravity(lat);
  const auto a = fine_align(s, o);
  ASSERT_TRUE(a) << a.error().message;
  const auto [ml_roll, ml_pitch] = level_of(mean_f);
  std::printf("roll - ML gravity direction: %.3g deg (data-limited sigma %.3g, floor %.3g; bias-limited %.3g)\n",
              rad_to_deg(a->euler.roll_rad - ml_roll), rad_to_deg(a->sigma_rad.x()), rad_to_deg(a->tilt_floor_rad),
              rad_to_deg(a->sigma_tilt_bias_limited_rad.x()));
  EXPECT_LT(std::abs(a->euler.roll_rad - ml_roll), a->sigma_rad.x());
  EXPECT_LT(std::abs(a->euler.pitch_rad - ml_pitch), a->sigma_rad.y());
  EXPECT_LT(a->sigma_rad.x(), 1.3 * a->tilt_floor_rad);
  // The bias-limited sigma is the 300 ug prior over g.
  EXPECT_NEAR(a->sigma_tilt_bias_limited_rad.x(), units::ug_to_mps2(300.0) / o.g_mps2, 0.1 * 3e-4);
  EXPECT_EQ(a->yaw_limited_by, "gyro_bias_prior");
  EXPECT_NEAR(a->sigma_yaw_bias_limited_rad, degph_to_radps(1.0) / (kOmegaIe * std::cos(lat)), 0.05 * 0.1);
  EXPECT_EQ(a->base, AlignBase::kStatic);
  EXPECT_TRUE(a->base_detected);
}

TEST(FineAlignment, NoTransportTermsSoNoUnstableLoop) {
  // The error dynamics have their eigenvalues on the imaginary axis (the
  // Coriolis and earth-rate rotations, integrators, and the drifts' decay):
  // no growing mode. The paper's transport terms with its signs would add a
  // real pole at +sqrt(g / R) (about 1.2e-3 /s): shown here so that the test
  // can tell.
  FineAlignmentOptions o;
  o.lat_rad = deg_to_rad(47.92);
  o.g_mps2 = gravity(o.lat_rad);
  const Eigen::Matrix3d C = dcm_from_euler({0.01, -0.02, 1.3});
  AlignMatrix A = fine_alignment_dynamics(C, o);
  const auto max_real = [](const AlignMatrix& M) {
    Eigen::EigenSolver<AlignMatrix> es(M);
    return es.eigenvalues().real().maxCoeff();
  };
  EXPECT_LT(max_real(A), 1e-9);
  const double R = 6.37e6;
  A(2, 1) = -1.0 / R;  // eps_N from V_E, eps_E from V_N: the copied signs
  A(3, 0) = 1.0 / R;
  EXPECT_GT(max_real(A), 0.5 * std::sqrt(o.g_mps2 / R));
}

// One-axis analogue of the filter's correlated noise: an angle theta driven
// by a gyro (noise density Ng, bias b), an angle reference z1 = theta + v1,
// and the gyro-derived rate z2 = -(b + mean noise over the step), whose noise
// is the noise that moved theta over the step (S = Ng^2).
TEST(CorrelatedSmoother, OneAxisAnalogueRmsMatchesSigma) {
  using Step2 = CorrelatedStep<2, 2>;
  using V2 = Eigen::Vector2d;
  using M2 = Eigen::Matrix2d;
  const double dt = 1.0, Ng = 1.0, r1 = 25.0, sb = 0.5;
  const int steps = 40, runs = 400;
  M2 Phi;
  Phi << 1.0, -dt, 0.0, 1.0;
  M2 H;
  H << 1.0, 0.0, 0.0, -1.0;
  M2 Q = M2::Zero();
  Q(0, 0) = Ng * Ng * dt;
  const M2 R = (V2() << r1, Ng * Ng / dt).finished().asDiagonal();
  M2 S = M2::Zero();
  S(0, 1) = Ng * Ng;  // cov(theta's step noise, z2's noise)
  std::mt19937_64 rng(99);
  std::normal_distribution<double> n01(0.0, 1.0);
  SigmaTally first, mid, bias, plain_first;
  for (int run = 0; run < runs; ++run) {
    V2 xt(3.0 * n01(rng), sb * n01(rng));
    V2 x(0.0, 0.0);
    x[0] = xt[0] + 3.0 * n01(rng);  // a start known to 3
    M2 P = M2::Zero();
    P(0, 0) = 9.0;
    P(1, 1) = sb * sb;
    std::vector<Step2> st;
    std::vector<V2> truth;
    std::vector<M2> Pprior;
    std::vector<V2> xprior;
    for (int k = 0; k < steps; ++k) {
      const double nbar = Ng / std::sqrt(dt) * n01(rng);
      xt[0] += -(xt[1] + nbar) * dt;
      const V2 z(xt[0] + std::sqrt(r1) * n01(rng), -(xt[1] + nbar));
      const V2 xp = Phi * x;
      const M2 Pp = Phi * P * Phi.transpose() + Q;
      const M2 Sinn = H * Pp * H.transpose() + R + H * S + S.transpose() * H.transpose();
      const Eigen::Matrix2d K = (Pp * H.transpose() + S) * Sinn.inverse();
      const V2 nu = z - H * xp;
      x = xp + K * nu;
      const M2 IKH = M2::Identity() - K * H;
      P = IKH * Pp * IKH.transpose() + K * R * K.transpose() - IKH * S * K.transpose() -
          K * S.transpose() * IKH.transpose();
      P = 0.5 * (P + P.transpose());
      st.push_back({Phi, K, H, nu, Sinn, x, P});
      truth.push_back(xt);
      Pprior.push_back(Pp);
      xprior.push_back(xp);
    }
    std::vector<V2> xs;
    std::vector<M2> Ps;
    ASSERT_TRUE(smooth_correlated(std::span<const Step2>(st), &xs, &Ps));
    first.add(xs[0][0] - truth[0][0], std::sqrt(Ps[0](0, 0)));
    mid.add(xs[steps / 2][0] - truth[steps / 2][0], std::sqrt(Ps[steps / 2](0, 0)));
    bias.add(xs[0][1] - truth[0][1], std::sqrt(Ps[0](1, 1)));
    // The plain recursion, which ignores S (what the smoother did before).
    V2 xp = st.back().x_post;
    M2 Pq = st.back().P_post;
    for (int k = steps - 2; k >= 0; --k) {
      const M2 G = st[k].P_post * Phi.transpose() * Pprior[k + 1].inverse();
      xp = st[k].x_post + G * (xp - xprior[k + 1]);
      Pq = st[k].P_post + G * (Pq - Pprior[k + 1]) * G.transpose();
    }
    plain_first.add(xp[0] - truth[0][0], std::sqrt(Pq(0, 0)));
  }
  std::printf("one-axis analogue, %d runs of %d steps:\n", runs, steps);
  const auto show = [](const char* w, const SigmaTally& r) { testutil::print_tally(std::string("  ") + w, r); };
  show("correlated RTS, angle at the first step", first);
  show("correlated RTS, angle mid-record", mid);
  show("correlated RTS, bias", bias);
  show("plain RTS (ignores S), first step", plain_first);
  for (const SigmaTally* r : {&first, &mid, &bias}) {
    EXPECT_GT(r->ratio(), 0.8);
    EXPECT_LT(r->ratio(), 1.25);
  }
  EXPECT_GT(plain_first.ratio(), 1.25);  // the analogue tells the two apart
}

// --------------------------------------------- recovery and limits (sim lab)

TEST(FineAlignment, MemsCannotGyrocompassAndSaysSo) {
  const double lat = deg_to_rad(45.0);
  const sim::ImuErrorModel m = sim::ImuErrorModel::mems();
  sim::Scenario sc(Eigen::Matrix3d::Identity(), {sim::Segment::hold(120.0)});
  sim::ImuSimulator imu(sim::Site{lat}, sc, m, 100.0, 3);
  const auto s = imu.all();
  FineAlignmentOptions o;
  o.lat_rad = lat;
  o.gyro_bias_sigma_radps = degph_to_radps(30.0);
  o.accel_bias_sigma_mps2 = units::ug_to_mps2(2000.0);
  const auto r = fine_align(s, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->gyrocompass_feasible) << r->feasibility_reason;
  EXPECT_FALSE(r->feasibility_reason.empty());
  EXPECT_GT(r->sigma_rad.z(), deg_to_rad(20.0));
  EXPECT_NEAR(r->euler.roll_rad, 0.0, deg_to_rad(0.5));  // leveling still works
}

TEST(FineAlignment, FeasibilityFromTheDataNotThePrior) {
  // A good tactical unit with a pessimistic prior (30 deg/h): the prior makes
  // the yaw sigma large, but the data show a gyrocompass is possible.
  Triad gyro = tactical_gyro(), accel = tactical_accel();
  Truth tr;
  const double lat = deg_to_rad(47.92);
  const auto s = simulate(dcm_from_euler({0.0, 0.0, 2.0}), lat, 120.0, 50.0, gyro, accel, {}, 21, &tr);
  FineAlignmentOptions o;
  o.lat_rad = lat;
  o.g_mps2 = gravity(lat);
  o.gyro_bias_sigma_radps = degph_to_radps(30.0);
  const auto r = fine_align(s, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->gyrocompass_feasible) << r->feasibility_reason;
  EXPECT_EQ(r->yaw_limited_by, "gyro_bias_prior");
}

TEST(FineAlignment, RejectsShortRecords) {
  sim::Scenario sc(Eigen::Matrix3d::Identity(), {sim::Segment::hold(5.0)});
  sim::ImuSimulator imu(sim::Site{0.5}, sc, sim::ImuErrorModel::tactical(), 100.0, 3);
  const auto s = imu.all();
  FineAlignmentOptions o;
  o.lat_rad = 0.5;
  const auto r = fine_align(s, o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("too short"), std::string::npos);
}

TEST(FineAlignment, NonFiniteInputEndsInAClearError) {
  Triad gyro = tactical_gyro(), accel = tactical_accel();
  Truth tr;
  auto s = simulate(Eigen::Matrix3d::Identity(), 0.8, 60.0, 50.0, gyro, accel, {}, 5, &tr);
  s[2000].omega_b_radps.x() = std::nan("");
  FineAlignmentOptions o;
  o.lat_rad = 0.8;
  o.base = AlignBase::kStatic;
  const auto r = fine_align(s, o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("sample 2000 (t = "), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("non-finite gyro reading"), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().kind, ErrorKind::kBadInput);
}

}  // namespace
}  // namespace ratebench::estimation
