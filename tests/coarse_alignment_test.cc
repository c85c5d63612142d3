// Coarse alignment recovers a known attitude, to the physical limits of
// docs/estimation.md, across latitudes, headings and grades.

#include <gtest/gtest.h>

#include "ratebench/core/attitude.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/coarse_alignment.h"

namespace ratebench::estimation {
namespace {

using units::deg_to_rad;

TEST(CoarseAlignment, PerfectImuGivesExactAttitude) {
  for (double lat : {-60.0, -20.0, 0.0, 35.0, 47.92, 70.0}) {
    for (double yaw : {0.0, 45.0, 135.0, 210.0, 359.0}) {
      const EulerZyx truth{deg_to_rad(0.4), deg_to_rad(-0.7), deg_to_rad(yaw)};
      sim::Scenario sc(dcm_from_euler(truth), {sim::Segment::hold(10.0)});
      sim::ImuSimulator imu(sim::Site{deg_to_rad(lat)}, sc, sim::ImuErrorModel::perfect(), 100.0, 1);
      const auto s = imu.all();
      const CoarseAlignment a = coarse_align(s, {deg_to_rad(lat)});
      EXPECT_NEAR(a.euler.roll_rad, truth.roll_rad, 1e-12) << lat << " " << yaw;
      EXPECT_NEAR(a.euler.pitch_rad, truth.pitch_rad, 1e-12);
      EXPECT_NEAR(wrap_pi(a.euler.yaw_rad - truth.yaw_rad), 0.0, 1e-9) << lat << " " << yaw;
    }
  }
}

TEST(CoarseAlignment, AccelBiasTiltsByBiasOverG) {
  sim::ImuErrorModel m;
  m.accel.bias = Eigen::Vector3d(0.0, units::ug_to_mps2(100.0), 0.0);
  sim::Scenario sc(Eigen::Matrix3d::Identity(), {sim::Segment::hold(10.0)});
  sim::ImuSimulator imu(sim::Site{deg_to_rad(45.0)}, sc, m, 100.0, 1);
  const auto s = imu.all();
  const CoarseAlignment a = coarse_align(s, {deg_to_rad(45.0)});
  // 100 micro-g gives about 20 arcsec (docs/estimation.md).
  EXPECT_NEAR(std::abs(units::rad_to_arcsec(a.euler.roll_rad)), 20.6, 0.5);
}

TEST(CoarseAlignment, EastGyroBiasTurnsAzimuthByBiasOverHorizontalEarthRate) {
  const double lat = deg_to_rad(45.0);
  sim::ImuErrorModel m;
  m.gyro.bias = Eigen::Vector3d(0.0, units::degph_to_radps(1.0), 0.0);  // body y = east at yaw 0
  sim::Scenario sc(Eigen::Matrix3d::Identity(), {sim::Segment::hold(10.0)});
  sim::ImuSimulator imu(sim::Site{lat}, sc, m, 100.0, 1);
  const auto s = imu.all();
  const CoarseAlignment a = coarse_align(s, {lat});
  // 1 deg/h at 45 degrees gives about 5.4 degrees.
  EXPECT_NEAR(std::abs(units::rad_to_deg(wrap_pi(a.euler.yaw_rad))), 5.4, 0.05);
}

TEST(CoarseAlignment, WhiteNoiseErrorMatchesReportedSigma) {
  // Monte Carlo: the spread of the estimates agrees with the reported sigma.
  const double lat = deg_to_rad(40.0);
  sim::ImuErrorModel m;
  m.gyro.white.setConstant(deg_to_rad(0.01) / 60.0);  // 0.01 deg/sqrt(h)
  m.accel.white.setConstant(units::ug_to_mps2(30.0));
  const EulerZyx truth{0.001, -0.002, deg_to_rad(77.0)};
  sim::Scenario sc(dcm_from_euler(truth), {sim::Segment::hold(300.0)});
  double se_roll = 0, se_yaw = 0, s_roll = 0, s_yaw = 0;
  const int runs = 50;
  for (int k = 0; k < runs; ++k) {
    sim::ImuSimulator imu(sim::Site{lat}, sc, m, 50.0, 100 + k);
    const auto s = imu.all();
    const CoarseAlignment a = coarse_align(s, {lat});
    se_roll += std::pow(a.euler.roll_rad - truth.roll_rad, 2);
    se_yaw += std::pow(wrap_pi(a.euler.yaw_rad - truth.yaw_rad), 2);
    s_roll += a.sigma_rad.x() * a.sigma_rad.x();
    s_yaw += a.sigma_rad.z() * a.sigma_rad.z();
  }
  const double rms_roll = std::sqrt(se_roll / runs), rms_yaw = std::sqrt(se_yaw / runs);
  const double sig_roll = std::sqrt(s_roll / runs), sig_yaw = std::sqrt(s_yaw / runs);
  EXPECT_LT(rms_roll / sig_roll, 1.5);
  EXPECT_GT(rms_roll / sig_roll, 1.0 / 1.5);
  EXPECT_LT(rms_yaw / sig_yaw, 1.5);
  EXPECT_GT(rms_yaw / sig_yaw, 1.0 / 1.5);
  // The white-noise floor: N / (sqrt(T) Omega cos L).
  const double floor_yaw = m.gyro.white.x() / std::sqrt(300.0) / (earth::kRate_radps * std::cos(lat));
  EXPECT_LT(rms_yaw, 1.3 * floor_yaw);
}

}  // namespace
}  // namespace ratebench::estimation
