// Coarse alignment recovers a known attitude, to the physical limits of
// docs/estimation.md, across latitudes, headings and tilts, against a static
// IMU written out below (its earth from testutil/earth_truth.h).

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/coarse_alignment.h"
#include "ratebench/testutil/earth_truth.h"
#include "ratebench/testutil/monte_carlo.h"

namespace ratebench::estimation {
namespace {

using units::deg_to_rad;

// ------------------------------------------------------------- the physics
// A static IMU written out here: C_n_b = Rz(yaw) Ry(pitch) Rx(roll), its
// gyros read C_b_n w_ie_n + b_g + white, its accelerometers -C_b_n g_n + b_a +
// white, with the earth from testutil/earth_truth.h (not core/earth.h).
struct StaticUnit {
  double lat_rad, roll_rad, pitch_rad, yaw_rad;
  Eigen::Vector3d b_g_radps, b_a_mps2;
};

std::vector<ImuSample> simulate_static(const StaticUnit& u, double T_s, double rate_hz, double arw_radpsqrts,
                                       double vrw_mpspsqrts, std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  const Eigen::Matrix3d C_n_b = (Eigen::AngleAxisd(u.yaw_rad, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(u.pitch_rad, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(u.roll_rad, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  const Eigen::Vector3d w_b = C_n_b.transpose() * testutil::earth_rate_ned_radps(u.lat_rad);
  const Eigen::Vector3d f_b =
      -(C_n_b.transpose() * Eigen::Vector3d(0.0, 0.0, testutil::normal_gravity_mps2(u.lat_rad)));
  const double dt = 1.0 / rate_hz;
  const size_t n = static_cast<size_t>(std::llround(T_s * rate_hz));
  std::vector<ImuSample> out(n);
  for (size_t k = 0; k < n; ++k) {
    out[k].t_s = static_cast<double>(k) * dt;
    for (int i = 0; i < 3; ++i) {
      out[k].omega_b_radps[i] = w_b[i] + u.b_g_radps[i] + arw_radpsqrts / std::sqrt(dt) * n01(rng);
      out[k].f_b_mps2[i] = f_b[i] + u.b_a_mps2[i] + vrw_mpspsqrts / std::sqrt(dt) * n01(rng);
    }
  }
  return out;
}

TEST(CoarseAlignment, PerfectImuGivesExactAttitude) {
  std::mt19937_64 rng(1);
  for (double lat : {-60.0, -20.0, 0.0, 35.0, 47.92, 70.0}) {
    for (double yaw : {0.0, 45.0, 135.0, 210.0, 359.0}) {
      const StaticUnit u{deg_to_rad(lat), deg_to_rad(0.4), deg_to_rad(-0.7), deg_to_rad(yaw), {0, 0, 0}, {0, 0, 0}};
      const auto s = simulate_static(u, 10.0, 100.0, 0.0, 0.0, rng);
      const CoarseAlignment a = coarse_align(s, {u.lat_rad});
      EXPECT_NEAR(a.euler.roll_rad, u.roll_rad, 1e-12) << lat << " " << yaw;
      EXPECT_NEAR(a.euler.pitch_rad, u.pitch_rad, 1e-12);
      EXPECT_NEAR(wrap_pi(a.euler.yaw_rad - u.yaw_rad), 0.0, 1e-9) << lat << " " << yaw;
    }
  }
}

TEST(CoarseAlignment, AccelBiasTiltsByBiasOverG) {
  std::mt19937_64 rng(1);
  const StaticUnit u{deg_to_rad(45.0), 0.0, 0.0, 0.0, {0, 0, 0}, {0.0, units::ug_to_mps2(100.0), 0.0}};
  const auto s = simulate_static(u, 10.0, 100.0, 0.0, 0.0, rng);
  const CoarseAlignment a = coarse_align(s, {u.lat_rad});
  // 100 micro-g gives about 20 arcsec (docs/estimation.md).
  EXPECT_NEAR(std::abs(units::rad_to_arcsec(a.euler.roll_rad)), 20.6, 0.5);
}

TEST(CoarseAlignment, EastGyroBiasTurnsAzimuthByBiasOverHorizontalEarthRate) {
  std::mt19937_64 rng(1);
  // Body y is east at yaw 0.
  const StaticUnit u{deg_to_rad(45.0), 0.0, 0.0, 0.0, {0.0, units::degph_to_radps(1.0), 0.0}, {0, 0, 0}};
  const auto s = simulate_static(u, 10.0, 100.0, 0.0, 0.0, rng);
  const CoarseAlignment a = coarse_align(s, {u.lat_rad});
  // 1 deg/h at 45 degrees gives about 5.4 degrees.
  EXPECT_NEAR(std::abs(units::rad_to_deg(wrap_pi(a.euler.yaw_rad))), 5.4, 0.05);
}

// ------------------------------------------------------------- Monte Carlo
struct CoarseMc {
  testutil::SigmaTally roll, pitch, yaw;
  double floor_yaw_rms = 0.0;  // RMS over the runs of N / (sqrt(T) Omega cos L)
};

// 200 units, each at its own latitude (20-60 deg either hemisphere), heading
// (0-360 deg) and tilt (+-2 deg), 300 s at 50 Hz. With bias_priors the
// turn-on biases are drawn at the priors the estimator is told.
CoarseMc coarse_monte_carlo(bool bias_priors, uint64_t seed) {
  // 0.01 deg/sqrt(h) and 30 micro-g/sqrt(Hz); turn-on biases 0.1 deg/h and 100 micro-g.
  const double arw = deg_to_rad(0.01) / 60.0, vrw = units::ug_to_mps2(30.0);
  const double sg = units::degph_to_radps(0.1), sa = units::ug_to_mps2(100.0), T = 300.0;
  std::mt19937_64 rng(testutil::mc_seed(seed));
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> n01(0.0, 1.0);
  CoarseMc mc;
  double floor2 = 0.0;
  const int runs = 200;
  for (int k = 0; k < runs; ++k) {
    StaticUnit u;
    u.lat_rad = deg_to_rad(20.0 + 40.0 * u01(rng)) * (u01(rng) < 0.5 ? -1.0 : 1.0);
    u.roll_rad = deg_to_rad(4.0 * (u01(rng) - 0.5));
    u.pitch_rad = deg_to_rad(4.0 * (u01(rng) - 0.5));
    u.yaw_rad = deg_to_rad(360.0 * u01(rng) - 180.0);
    u.b_g_radps.setZero();
    u.b_a_mps2.setZero();
    if (bias_priors) {
      for (int i = 0; i < 3; ++i) u.b_g_radps[i] = sg * n01(rng), u.b_a_mps2[i] = sa * n01(rng);
    }
    const auto s = simulate_static(u, T, 50.0, arw, vrw, rng);
    CoarseAlignmentOptions o{u.lat_rad};
    if (bias_priors) o.gyro_bias_sigma_radps = sg, o.accel_bias_sigma_mps2 = sa;
    const CoarseAlignment a = coarse_align(s, o);
    mc.roll.add(a.euler.roll_rad - u.roll_rad, a.sigma_rad.x());
    mc.pitch.add(a.euler.pitch_rad - u.pitch_rad, a.sigma_rad.y());
    mc.yaw.add(wrap_pi(a.euler.yaw_rad - u.yaw_rad), a.sigma_rad.z());
    floor2 += std::pow(arw / (std::sqrt(T) * testutil::kEarthRate_radps * std::cos(u.lat_rad)), 2) / runs;
  }
  mc.floor_yaw_rms = std::sqrt(floor2);
  const double d = deg_to_rad(1.0);
  testutil::print_tally("coarse roll", mc.roll, d, "deg");
  testutil::print_tally("coarse pitch", mc.pitch, d, "deg");
  testutil::print_tally("coarse yaw", mc.yaw, d, "deg");
  std::printf("coarse yaw white-noise floor (rms over the runs) %.4f deg\n", mc.floor_yaw_rms / d);
  return mc;
}

// White noise alone: every sigma matches its errors (RMS error over RMS
// sigma within 0.8-1.25), and the yaw is at its white-noise floor
// N / (sqrt(T) Omega cos L) (docs/estimation.md) within the same band.
TEST(CoarseAlignment, WhiteNoiseErrorMatchesReportedSigmaAndTheFloor) {
  const CoarseMc mc = coarse_monte_carlo(false, 100);
  testutil::expect_ratio_in_band("roll", mc.roll);
  testutil::expect_ratio_in_band("pitch", mc.pitch);
  testutil::expect_ratio_in_band("yaw", mc.yaw);
  testutil::expect_gaussian_coverage("yaw", mc.yaw);
  EXPECT_GT(mc.yaw.rms_error() / mc.floor_yaw_rms, 0.8);
  EXPECT_LT(mc.yaw.rms_error() / mc.floor_yaw_rms, 1.25);
}

// Turn-on biases drawn at the priors given: the sigmas carry them (an east
// gyro bias turns yaw by eps_E / (Omega cos L), an accelerometer bias tilts
// by b / g) and still match the errors.
TEST(CoarseAlignment, BiasPriorsEnterTheSigmasAndMatchTheErrors) {
  const CoarseMc mc = coarse_monte_carlo(true, 300);
  testutil::expect_ratio_in_band("roll", mc.roll);
  testutil::expect_ratio_in_band("pitch", mc.pitch);
  testutil::expect_ratio_in_band("yaw", mc.yaw);
  EXPECT_GT(mc.yaw.rms_error(), 2.0 * mc.floor_yaw_rms);  // the biases (0.54 deg), not the noise, set it here
}

}  // namespace
}  // namespace ratebench::estimation
