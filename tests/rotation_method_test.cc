// The rotation method: exact recovery on perfect data (with tilt, any
// heading, turn and latitude), the paper's checks, the drift model and the
// logs' structure. Its Monte Carlo against an independent simulator (the
// white-noise floor, every sigma, the usable test) is rotation_mc_test.cc.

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
  // Two periods, one turn, no encoder: 7 residuals and the scale prior, 6 parameters.
  EXPECT_EQ(r->periods.size(), 2u);
  EXPECT_EQ(r->test.dof, 2);
  EXPECT_TRUE(r->test.usable) << "chi2 " << r->test.chi2;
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
  EXPECT_FALSE(r->test.usable) << "chi2 " << r->test.chi2 << " on " << r->test.dof;
  EXPECT_LT(r->test.p_value, 1e-6);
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

// The table's angle at each sample of a scenario: the turns about body z so far.
std::vector<double> table_of(const sim::Scenario& sc, const std::vector<ImuSample>& s) {
  std::vector<double> out;
  for (const ImuSample& x : s) {
    double a = 0.0, t0 = 0.0;
    for (size_t i = 0; i < sc.segments().size(); ++i) {
      const Segment& seg = sc.segments()[i];
      if (x.t_s > t0) a += sc.turned_rad(i, x.t_s - t0);
      t0 += seg.duration_s;
    }
    out.push_back(units::rad_to_deg(a));
  }
  return out;
}

TEST(RotationMethod, DriftCovarianceOfAdjacentMeansIsTwiceTheAllanVariance) {
  // Adjacent periods of length T: E[(mean2 - mean1)^2] = 2 avar(T), written
  // out for each drift model (IEEE 952 / SP 1065 forms).
  const double T = 150.0;
  const std::vector<double> t0{0.0, T}, t1{T, 2 * T};
  const auto diff_var = [&](const RotationNoise& n) {
    const Eigen::MatrixXd G = drift_mean_covariance(t0, t1, n, 0);
    return G(0, 0) + G(1, 1) - 2 * G(0, 1);
  };
  RotationNoise rw;
  rw.rate_random_walk_radpsps.setConstant(1e-7);
  EXPECT_NEAR(diff_var(rw), 2 * 1e-14 * T / 3, 1e-9 * 2e-14 * T / 3);
  RotationNoise fl;
  fl.bias_instability_radps.setConstant(2e-6);
  EXPECT_NEAR(diff_var(fl), 2 * 2 * std::log(2.0) / M_PI * 4e-12, 1e-9 * 4e-12);
  RotationNoise gm;  // tau >> T: a random walk with K^2 = 2 sigma^2 / tau
  gm.gm_sigma_radps.setConstant(1e-6);
  gm.gm_tau_s.setConstant(1e6);
  EXPECT_NEAR(diff_var(gm), 2 * (2e-12 / 1e6) * T / 3, 1e-3 * 2 * (2e-12 / 1e6) * T / 3);
  // tau << T: white noise of density sqrt(2 sigma^2 tau): var of each mean 2 sigma^2 tau / T.
  gm.gm_tau_s.setConstant(0.01);
  EXPECT_NEAR(diff_var(gm), 2 * 2e-12 * 0.01 / T, 1e-3 * 2 * 2e-12 * 0.01 / T);
  // Apart by a gap g, a random walk adds the gap: K^2 (2 T/3 + g).
  const double g = 40.0;
  const Eigen::MatrixXd G = drift_mean_covariance({0.0, T + g}, {T, 2 * T + g}, rw, 0);
  EXPECT_NEAR(G(0, 0) + G(1, 1) - 2 * G(0, 1), 1e-14 * (2 * T / 3 + g), 1e-9 * 1e-14 * T);
}

TEST(RotationMethod, EveryPeriodAndTurnOfAFourPositionLogIsUsed) {
  const double lat = deg_to_rad(47.92);
  sim::ImuErrorModel m = sim::ImuErrorModel::tactical();
  const double q = deg_to_rad(90.0);
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  const sim::Scenario sc(
      dcm_from_euler({deg_to_rad(0.2), deg_to_rad(-0.1), deg_to_rad(75.0)}),
      {Segment::hold(120.0), Segment::turn(12.0, z, q), Segment::hold(120.0), Segment::turn(12.0, z, q),
       Segment::hold(120.0), Segment::turn(12.0, z, q), Segment::hold(120.0)});
  sim::ImuSimulator imu(sim::Site{lat}, sc, m, 50.0, 5);
  const auto s = imu.all();
  RotationOptions o;
  o.lat_rad = lat;
  const auto r = rotation_method(s, o);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->periods.size(), 4u);
  ASSERT_EQ(r->turns.size(), 3u);
  EXPECT_EQ(r->test.dof, 3 * 4 - 4);
  for (const RotationTurn& t : r->turns) EXPECT_NEAR(t.fitted_rad, q, 5 * t.sigma_fitted_rad + deg_to_rad(0.01));
  // With the encoder, each turn is measured twice: three more degrees of freedom.
  const std::vector<double> table = table_of(sc, s);
  const auto rt = rotation_method(s, o, table);
  ASSERT_TRUE(rt) << rt.error().message;
  EXPECT_EQ(rt->test.dof, 3 * 4 - 4 + 3);
  EXPECT_FALSE(rt->table_reversed);
  for (const RotationTurn& t : rt->turns) {
    EXPECT_TRUE(t.has_table);
    EXPECT_NEAR(t.table_rad, q, 1e-9);
    EXPECT_NEAR(t.fitted_rad, q, 4 * t.sigma_fitted_rad);
  }
  const double yaw0 = euler_from_dcm(sc.C_n_b(0.0)).yaw_rad;
  EXPECT_NEAR(wrap_pi(rt->least_squares.azimuth_rad - yaw0), 0.0, 4 * rt->least_squares.sigma_azimuth_rad);
  // Four headings pin the biases better than two.
  const RotationOptions o2 = o;
  const sim::Scenario two(sc.C_n_b(0.0), {Segment::hold(120.0), Segment::turn(12.0, z, q), Segment::hold(120.0)});
  sim::ImuSimulator imu2(sim::Site{lat}, two, m, 50.0, 5);
  const auto r2 = rotation_method(imu2.all(), o2);
  ASSERT_TRUE(r2);
  EXPECT_LT(r->least_squares.sigma_gyro_bias_radps.x(), r2->least_squares.sigma_gyro_bias_radps.x());
}

TEST(RotationMethod, AReversedEncoderIsTurnedRoundAndAGyroScaleOutsideItsPriorFails) {
  const double lat = deg_to_rad(40.0);
  sim::ImuErrorModel m = sim::ImuErrorModel::tactical();
  const auto sc = rotation_scenario(0.0, 0.0, deg_to_rad(200.0), deg_to_rad(150.0));
  sim::ImuSimulator imu(sim::Site{lat}, sc, m, 50.0, 9);
  auto s = imu.all();
  std::vector<double> table = table_of(sc, s);
  for (double& v : table) v = -v;  // an encoder counting about up
  RotationOptions o;
  o.lat_rad = lat;
  auto r = rotation_method(s, o, table);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->table_reversed);
  EXPECT_TRUE(r->test.usable) << r->test.chi2;
  // The gyros read the turn 1 % long: ten times the scale-factor prior, and
  // the encoder says so.
  const double t_turn0 = 180.0, t_turn1 = 200.0;
  for (auto& x : s) {
    if (x.t_s > t_turn0 && x.t_s < t_turn1 + 1.0) {
      const double rate = x.omega_b_radps.z() - imu.gyro_turn_on_bias().z();
      x.omega_b_radps.z() += 0.01 * rate;
    }
  }
  r = rotation_method(s, o, table);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->test.usable) << r->test.chi2;
}

}  // namespace
}  // namespace ratebench::estimation
