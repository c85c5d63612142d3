// The truth model: a perfect IMU reads exactly what physics says, turns end
// where they should, and the error model adds what it claims to.

#include <gtest/gtest.h>

#include <cmath>

#include "ratebench/core/attitude.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench::sim {
namespace {

using units::deg_to_rad;

TEST(Truth, PerfectStaticImuReadsEarthRateAndGravity) {
  const Site site{deg_to_rad(47.92), 250.0, 0.0};
  const Eigen::Matrix3d C = dcm_from_euler({deg_to_rad(0.3), deg_to_rad(-0.2), deg_to_rad(123.0)});
  Scenario sc(C, {Segment::hold(10.0)});
  ImuSimulator sim(site, sc, ImuErrorModel::perfect(), 100.0, 1);
  const auto s = sim.all();
  ASSERT_EQ(s.size(), 1000u);
  const Eigen::Vector3d w_b = C.transpose() * earth::earth_rate_n_radps(site.lat_rad);
  const Eigen::Vector3d f_b = -(C.transpose() * Eigen::Vector3d(0, 0, site.gravity_mps2()));
  EXPECT_MAT_NEAR(s[500].omega_b_radps, w_b, 1e-15);
  EXPECT_MAT_NEAR(s[500].f_b_mps2, f_b, 1e-12);
  EXPECT_NEAR(s.back().t_s, 10.0, 1e-12);
}

TEST(Truth, IntegratedGyroOfATurnGivesItsAngle) {
  const Site site{deg_to_rad(30.0), 0.0, 0.0};
  Scenario sc(Eigen::Matrix3d::Identity(),
              {Segment::hold(1.0), Segment::turn(9.0, Eigen::Vector3d::UnitZ(), deg_to_rad(90.0)), Segment::hold(1.0)});
  EXPECT_MAT_NEAR(sc.C_n_b(100.0), rot_z(deg_to_rad(90.0)), 1e-12);
  ImuSimulator sim(site, sc, ImuErrorModel::perfect(), 200.0, 1);
  double angle = 0.0;
  for (const ImuSample& s : sim.all()) angle += s.omega_b_radps.z() * sim.dt_s();
  // The earth rate adds -omega sin(L) over 11 s.
  EXPECT_NEAR(angle, deg_to_rad(90.0) - earth::kRate_radps * 0.5 * 11.0, 1e-9);
}

TEST(Truth, WhiteNoiseHasTheStatedDensity) {
  ImuErrorModel m;
  m.gyro.white.setConstant(1e-4);  // rad/sqrt(s)
  Scenario sc(Eigen::Matrix3d::Identity(), {Segment::hold(100.0)});
  ImuSimulator sim(Site{}, sc, m, 400.0, 11);
  const auto s = sim.all();
  double sum = 0, sum2 = 0;
  for (const auto& x : s) {
    sum += x.omega_b_radps.x();
    sum2 += x.omega_b_radps.x() * x.omega_b_radps.x();
  }
  const double n = static_cast<double>(s.size());
  const double sd = std::sqrt(sum2 / n - (sum / n) * (sum / n));
  EXPECT_NEAR(sd, 1e-4 * std::sqrt(400.0), 0.02 * 1e-4 * std::sqrt(400.0));
}

TEST(Truth, EachPowerOnDrawsANewTurnOnBiasReproducibly) {
  Scenario sc(Eigen::Matrix3d::Identity(), {Segment::hold(1.0)});
  ImuSimulator a(Site{}, sc, ImuErrorModel::tactical(), 100.0, 42);
  ImuSimulator b(Site{}, sc, ImuErrorModel::tactical(), 100.0, 42);
  const Eigen::Vector3d first = a.gyro_turn_on_bias();
  EXPECT_EQ(first, b.gyro_turn_on_bias());
  a.power_on();
  EXPECT_NE(first, a.gyro_turn_on_bias());
}

}  // namespace
}  // namespace ratebench::sim
