// The rotation method: exact recovery on perfect data (with tilt, any
// heading, turn and latitude), the paper's checks, and Monte Carlo error
// against the white-noise limit and against the estimator's own sigma.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "ratebench/core/attitude.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/rotation_method.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench::estimation {
namespace {

using sim::Segment;
using units::deg_to_rad;
using units::degph_to_radps;

struct Case {
  double lat_deg, yaw_deg, turn_deg;
};

sim::Scenario rotation_scenario(double roll, double pitch, double yaw, double turn, double hold_s = 180.0) {
  return sim::Scenario(
      dcm_from_euler({roll, pitch, yaw}),
      {Segment::hold(hold_s), Segment::turn(20.0, Eigen::Vector3d::UnitZ(), turn), Segment::hold(hold_s)});
}

class RotationRecovery : public ::testing::TestWithParam<Case> {};

TEST_P(RotationRecovery, PerfectDataGivesTheTruthDespiteTilt) {
  const Case c = GetParam();
  const double lat = deg_to_rad(c.lat_deg);
  sim::ImuErrorModel m;
  m.gyro.bias = Eigen::Vector3d(degph_to_radps(1.2), degph_to_radps(-0.8), degph_to_radps(2.0));
  m.accel.bias = Eigen::Vector3d::Zero();
  // The table axis is vertical; the IMU sits 0.3 deg tilted on it, so the
  // turn is about body z and the tilt follows the IMU around.
  const auto sc = rotation_scenario(deg_to_rad(0.3), deg_to_rad(-0.2), deg_to_rad(c.yaw_deg), deg_to_rad(c.turn_deg));
  sim::ImuSimulator imu(sim::Site{lat}, sc, m, 50.0, 1);
  const auto s = imu.all();
  RotationOptions o;
  o.lat_rad = lat;
  const auto r = rotation_method(s, o);
  ASSERT_TRUE(r) << r.error().message;
  // The truth: heading of body x before the turn, and the turn about the vertical.
  const double yaw0 = euler_from_dcm(sc.C_n_b(0.0)).yaw_rad;
  const double yaw1 = euler_from_dcm(sc.C_n_b(sc.duration_s())).yaw_rad;
  for (const RotationEstimate* e : {&r->least_squares, &r->closed_form}) {
    EXPECT_NEAR(wrap_pi(e->azimuth_rad - yaw0), 0.0, deg_to_rad(0.002)) << c.yaw_deg << " " << c.turn_deg;
    EXPECT_NEAR(wrap_pi(e->rotation_rad - (yaw1 - yaw0)), 0.0, deg_to_rad(0.002));
    EXPECT_NEAR(e->rotation_rad, deg_to_rad(c.turn_deg), deg_to_rad(0.05));
    // Tilt compensated: far below the 0.05 deg/h leak of the uncompensated method.
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(units::radps_to_degph(e->gyro_bias_radps[i] - m.gyro.bias[i]), 0.0, 1e-3);
  }
  EXPECT_TRUE(r->checks.rotation_ok);
  EXPECT_TRUE(r->checks.azimuth_ok);
  EXPECT_TRUE(r->checks.z_ok);
  EXPECT_NEAR(r->checks.A_rad, r->checks.B_rad, deg_to_rad(0.01));
  // The gaps go the short way round: facing north, C and D may sit either side of 0/360 deg.
  EXPECT_LT(r->checks.rotation_gap_rad(), deg_to_rad(0.01));
  EXPECT_LT(r->checks.azimuth_gap_rad(), deg_to_rad(0.01));
}

INSTANTIATE_TEST_SUITE_P(Cases, RotationRecovery,
                         ::testing::Values(Case{47.92, 30.0, 90.0}, Case{47.92, 200.0, 90.0}, Case{-35.0, 310.0, 135.0},
                                           Case{10.0, 95.0, 180.0}, Case{60.0, 0.0, -120.0}, Case{30.0, 170.0, 250.0},
                                           Case{0.0, 45.0, 90.0}, Case{47.92, 359.99, 90.0}, Case{47.92, 0.01, -90.0}));

TEST(RotationChecks, TheGapsAreTheShorterWayRoundTheCircle) {
  RotationChecks c;
  c.C_rad = units::deg_to_rad(359.9);
  c.D_rad = units::deg_to_rad(0.1);
  EXPECT_NEAR(units::rad_to_deg(c.azimuth_gap_rad()), 0.2, 1e-9);  // not 359.8: an IMU facing north
  c.A_rad = units::deg_to_rad(179.0);
  c.B_rad = units::deg_to_rad(-179.0);
  EXPECT_NEAR(units::rad_to_deg(c.rotation_gap_rad()), 2.0, 1e-9);
  c.A_rad = units::deg_to_rad(90.0);
  c.B_rad = units::deg_to_rad(93.0);
  EXPECT_NEAR(units::rad_to_deg(c.rotation_gap_rad()), 3.0, 1e-9);
}

TEST(RotationMethod, UncompensatedTiltWouldLeakVerticalEarthRate) {
  // The size of the effect the compensation removes (docs/estimation.md):
  // 0.3 deg of tilt times the vertical earth rate at 47.92 deg.
  const double leak = deg_to_rad(0.3) * earth::kRate_radps * std::sin(deg_to_rad(47.92));
  EXPECT_NEAR(units::radps_to_degph(leak), 0.058, 0.002);
}

TEST(RotationMethod, ChecksFailWhenTheBiasJumpsDuringTheTurn) {
  // Two records from different turn-ons glued together are not one rotation
  // trial: the checks must say so.
  const double lat = deg_to_rad(45.0);
  const auto sc = rotation_scenario(0.0, 0.0, deg_to_rad(60.0), deg_to_rad(90.0));
  sim::ImuErrorModel m;
  sim::ImuSimulator imu(sim::Site{lat}, sc, m, 50.0, 1);
  auto s = imu.all();
  for (auto& x : s) {
    if (x.t_s > 190.0) x.omega_b_radps += Eigen::Vector3d(degph_to_radps(8.0), degph_to_radps(-8.0), 0.0);
  }
  RotationOptions o;
  o.lat_rad = lat;
  const auto r = rotation_method(s, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->checks.rotation_ok && r->checks.azimuth_ok);
}

TEST(RotationMethod, MemsBiasesAreFoundWithinTheirSigma) {
  // A MEMS unit's large biases are separated by the rotation; its noise
  // limits the azimuth to degrees, and the least squares says how well.
  const double lat = deg_to_rad(35.0);
  sim::ImuErrorModel m = sim::ImuErrorModel::mems();
  m.gyro.gm_sigma.setZero();
  m.gyro.M.setZero();
  const auto sc = rotation_scenario(deg_to_rad(0.5), deg_to_rad(-0.4), deg_to_rad(250.0), deg_to_rad(180.0));
  sim::ImuSimulator imu(sim::Site{lat}, sc, m, 100.0, 77);
  const Eigen::Vector3d bias = imu.gyro_turn_on_bias();
  const auto s = imu.all();
  RotationOptions o;
  o.lat_rad = lat;
  const auto r = rotation_method(s, o);
  ASSERT_TRUE(r) << r.error().message;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r->least_squares.gyro_bias_radps[i], bias[i], 4 * r->least_squares.sigma_gyro_bias_radps[i]) << i;
    EXPECT_LT(r->least_squares.sigma_gyro_bias_radps[i], degph_to_radps(5.0));
  }
  // The azimuth is only as good as the MEMS noise allows, and says so.
  const double yaw0 = euler_from_dcm(sc.C_n_b(0.0)).yaw_rad;
  EXPECT_NEAR(wrap_pi(r->least_squares.azimuth_rad - yaw0), 0.0, 4 * r->least_squares.sigma_azimuth_rad);
  EXPECT_GT(r->least_squares.sigma_azimuth_rad, 0.9 * r->azimuth_floor_rad);
  EXPECT_GT(r->least_squares.sigma_azimuth_rad, deg_to_rad(1.0));
}

TEST(RotationMethod, NoTurnIsBadInputThatSaysWhatToRecord) {
  sim::Scenario sc(Eigen::Matrix3d::Identity(), {Segment::hold(200.0)});
  sim::ImuSimulator imu(sim::Site{deg_to_rad(45.0)}, sc, sim::ImuErrorModel::tactical(), 50.0, 1);
  const auto s = imu.all();
  RotationOptions o;
  o.lat_rad = deg_to_rad(45.0);
  const auto r = rotation_method(s, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::kBadInput);
  EXPECT_NE(r.error().message.find("no turn found"), std::string::npos);
}

TEST(RotationMethod, MonteCarloErrorAtTheWhiteNoiseLimitAndConsistentSigma) {
  const double lat = deg_to_rad(47.92);
  sim::ImuErrorModel m = sim::ImuErrorModel::tactical();
  m.gyro.gm_sigma.setZero();  // white noise only: the limit is defined for it
  m.accel.gm_sigma.setZero();
  m.gyro.M.setZero();
  const double N = m.gyro.white.x();
  const auto sc = rotation_scenario(deg_to_rad(0.2), deg_to_rad(0.1), deg_to_rad(123.0), deg_to_rad(90.0));
  const double yaw0 = euler_from_dcm(sc.C_n_b(0.0)).yaw_rad;
  const int runs = 50;
  double se_ls = 0, se_cf = 0, s2_ls = 0, se_bx = 0, s2_bx = 0;
  double T1 = 0, T2 = 0;
  for (int k = 0; k < runs; ++k) {
    sim::ImuSimulator imu(sim::Site{lat}, sc, m, 50.0, 1000 + static_cast<uint64_t>(k));
    const Eigen::Vector3d bias = imu.gyro_turn_on_bias();
    const auto s = imu.all();
    RotationOptions o;
    o.lat_rad = lat;
    const auto r = rotation_method(s, o);
    ASSERT_TRUE(r) << r.error().message;
    se_ls += std::pow(wrap_pi(r->least_squares.azimuth_rad - yaw0), 2);
    se_cf += std::pow(wrap_pi(r->closed_form.azimuth_rad - yaw0), 2);
    s2_ls += std::pow(r->least_squares.sigma_azimuth_rad, 2);
    se_bx += std::pow(r->least_squares.gyro_bias_radps.x() - bias.x(), 2);
    s2_bx += std::pow(r->least_squares.sigma_gyro_bias_radps.x(), 2);
    T1 = r->before.duration_s();
    T2 = r->after.duration_s();
  }
  const double rms_ls = std::sqrt(se_ls / runs), rms_cf = std::sqrt(se_cf / runs);
  const double sigma_ls = std::sqrt(s2_ls / runs);
  const double W = earth::kRate_radps * std::cos(lat);
  const double limit = N * std::sqrt(1 / T1 + 1 / T2) / (2 * std::sin(deg_to_rad(45.0)) * W);
  std::printf("rotation MC: LS rms %.4f deg, sigma %.4f deg, closed form rms %.4f deg, limit %.4f deg\n",
              units::rad_to_deg(rms_ls), units::rad_to_deg(sigma_ls), units::rad_to_deg(rms_cf),
              units::rad_to_deg(limit));
  EXPECT_LT(rms_ls, 1.3 * limit) << "rms " << units::rad_to_deg(rms_ls) << " deg, limit " << units::rad_to_deg(limit);
  EXPECT_LT(rms_ls / sigma_ls, 1.5);
  EXPECT_GT(rms_ls / sigma_ls, 1 / 1.5);
  EXPECT_LT(std::sqrt(se_bx / s2_bx), 1.5);
  EXPECT_GT(std::sqrt(se_bx / s2_bx), 1 / 1.5);
  // The closed form spends part of the data on the turn angle, which the
  // least squares takes from the gyros: it is less accurate, but not by much.
  EXPECT_LT(rms_cf, 2.0 * limit) << "closed form rms " << units::rad_to_deg(rms_cf) << " deg";
}

}  // namespace
}  // namespace ratebench::estimation
