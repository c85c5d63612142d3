// Core pieces: clocks, earth model, attitude conventions, units, Result.

#include <gtest/gtest.h>

#include <chrono>
#include <random>
#include <thread>

#include "ratebench/core/attitude.h"
#include "ratebench/core/clock.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/result.h"
#include "ratebench/core/units.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench {
namespace {

TEST(Clock, ManualClockMovesOnlyWhenTold) {
  ManualClock c(5);
  EXPECT_EQ(c.now_ns(), 5);
  c.sleep_for_s(3600.0);
  EXPECT_EQ(c.now_ns(), 5 + 3600'000'000'000);
  c.sleep_until_ns(10);  // in the past: no change
  EXPECT_EQ(c.now_ns(), 5 + 3600'000'000'000);
  c.advance_ns(1);
  EXPECT_EQ(c.now_ns(), 5 + 3600'000'000'001);
}

TEST(Clock, ScaledClockSleepReachesItsTargetInSimulatedTime) {
  ScaledClock c(10000.0);
  const int64_t t0 = c.now_ns();
  c.sleep_for_s(2.0);  // 0.2 ms of wall time
  EXPECT_GE(c.now_ns() - t0, 2'000'000'000);
}

// A thread that is past its own schedule by more than the lag limit slows a
// paced clock; time never goes back across a change; the floor holds; and
// the clock speeds up again to its maximum once sleepers wake on time.
TEST(Clock, APacedClockSlowsWhenAThreadFallsBehindAndRecovers) {
  ScaledClock c(10000.0, ScaledClock::Pacing{2500.0, 100.0});
  EXPECT_TRUE(c.paced());
  c.sleep_for_s(1.0);  // this thread's first wake
  // Fall behind: a target 1 s ahead, then work (spin) until 300 s past it.
  const int64_t target = c.now_ns() + 1'000'000'000;
  while (c.now_ns() < target + 300'000'000'000) {
  }
  const int64_t before = c.now_ns();
  c.sleep_until_ns(target);
  EXPECT_EQ(c.slowdowns(), 1);
  EXPECT_DOUBLE_EQ(c.speed(), 7000.0);
  EXPECT_GE(c.now_ns(), before);
  // An old deadline (before the last wake) is not lag.
  c.sleep_until_ns(target);
  EXPECT_EQ(c.slowdowns(), 1);
  // Repeated lag stops at the floor (one change per 20 ms of wall time).
  for (int i = 0; i < 400 && c.speed() > 2500.0; ++i) {
    const int64_t t = c.now_ns() + 1'000'000;
    const auto wall_end = std::chrono::steady_clock::now() + std::chrono::milliseconds(21);
    while (std::chrono::steady_clock::now() < wall_end || c.now_ns() < t + 200'000'000'000) {
    }
    c.sleep_until_ns(t);
  }
  EXPECT_DOUBLE_EQ(c.speed(), 2500.0);
  EXPECT_DOUBLE_EQ(c.lowest_speed(), 2500.0);
  // On time again: back to the maximum (sleeps of 1 s are 0.1-0.4 ms of wall).
  int64_t prev = c.now_ns();
  for (int i = 0; i < 2'000'000 && c.speed() < 10000.0; ++i) {
    c.sleep_for_s(1.0);
    const int64_t now = c.now_ns();
    ASSERT_GE(now, prev);
    prev = now;
  }
  EXPECT_DOUBLE_EQ(c.speed(), 10000.0);
}

TEST(Clock, AnUnpacedClockKeepsItsSpeed) {
  ScaledClock c(10000.0);
  EXPECT_FALSE(c.paced());
  c.sleep_for_s(1.0);
  const int64_t target = c.now_ns() + 1'000'000'000;
  while (c.now_ns() < target + 300'000'000'000) {
  }
  c.sleep_until_ns(target);
  EXPECT_DOUBLE_EQ(c.speed(), 10000.0);
  EXPECT_EQ(c.slowdowns(), 0);
}

TEST(Clock, MonotonicClockNeverGoesBack) {
  MonotonicClock c;
  int64_t prev = c.now_ns();
  for (int i = 0; i < 1000; ++i) {
    const int64_t now = c.now_ns();
    ASSERT_GE(now, prev);
    prev = now;
  }
}

TEST(Earth, NormalGravityMatchesWgs84) {
  // WGS-84 normal gravity on the ellipsoid at the equator and the poles.
  EXPECT_NEAR(earth::normal_gravity_mps2(0.0, 0.0), 9.7803253359, 1e-9);
  EXPECT_NEAR(earth::normal_gravity_mps2(units::deg_to_rad(90.0), 0.0), 9.8321849378, 1e-9);
  EXPECT_NEAR(earth::normal_gravity_mps2(units::deg_to_rad(-90.0), 0.0), 9.8321849378, 1e-9);
  // GRS-80's series 9.780327 (1 + 0.0053024 sin^2 L - 0.0000058 sin^2 2L), good to a few um/s^2.
  for (double lat_deg : {15.0, 30.0, 45.0, 60.0, 75.0}) {
    const double s = std::sin(units::deg_to_rad(lat_deg)), s2 = std::sin(units::deg_to_rad(2 * lat_deg));
    EXPECT_NEAR(earth::normal_gravity_mps2(units::deg_to_rad(lat_deg), 0.0),
                9.780327 * (1 + 0.0053024 * s * s - 0.0000058 * s2 * s2), 5e-6);
  }
  // Free-air gradient about -3.086e-6 s^-2 per metre.
  const double g45 = earth::normal_gravity_mps2(units::deg_to_rad(45.0), 0.0);
  EXPECT_NEAR(earth::normal_gravity_mps2(units::deg_to_rad(45.0), 1000.0) - g45, -3.086e-3, 2e-6);
}

TEST(Earth, EarthRateInNed) {
  const double lat = units::deg_to_rad(47.92);
  const Eigen::Vector3d w = earth::earth_rate_n_radps(lat);
  EXPECT_NEAR(w.norm(), earth::kRate_radps, 1e-18);
  EXPECT_GT(w.x(), 0.0);
  EXPECT_LT(w.z(), 0.0);  // earth rate points up in the northern hemisphere
  EXPECT_EQ(w.y(), 0.0);
}

TEST(Earth, RadiiOfCurvature) {
  EXPECT_NEAR(earth::meridian_radius_m(0.0), 6335439.327, 1e-3);
  EXPECT_NEAR(earth::prime_vertical_radius_m(0.0), 6378137.0, 1e-6);
}

TEST(Attitude, EulerDcmRoundTrip) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-3.1, 3.1), p(-1.5, 1.5);
  for (int i = 0; i < 1000; ++i) {
    const EulerZyx e{u(rng), p(rng), u(rng)};
    const Eigen::Matrix3d C = dcm_from_euler(e);
    EXPECT_MAT_NEAR(C * C.transpose(), Eigen::Matrix3d::Identity(), 1e-12);
    const EulerZyx b = euler_from_dcm(C);
    EXPECT_NEAR(b.roll_rad, e.roll_rad, 1e-9);
    EXPECT_NEAR(b.pitch_rad, e.pitch_rad, 1e-9);
    EXPECT_NEAR(b.yaw_rad, e.yaw_rad, 1e-9);
    EXPECT_MAT_NEAR(quat_from_dcm(C).toRotationMatrix(), C, 1e-12);
  }
}

TEST(Attitude, YawIsHeadingOfBodyXClockwiseFromNorth) {
  const Eigen::Matrix3d C = dcm_from_euler({0.0, 0.0, units::deg_to_rad(90.0)});
  EXPECT_MAT_NEAR(C * Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), 1e-15);  // body x points east
}

TEST(Attitude, LevelImuReadsMinusGOnZ) {
  const Eigen::Matrix3d C_n_b = Eigen::Matrix3d::Identity();
  const Eigen::Vector3d f_b = -(C_n_b.transpose() * earth::gravity_n_mps2(9.81));
  EXPECT_MAT_NEAR(f_b, Eigen::Vector3d(0, 0, -9.81), 1e-15);
  // Positive roll lowers the right wing (body y): f_y turns negative.
  const Eigen::Matrix3d C_roll = dcm_from_euler({0.1, 0.0, 0.0});
  EXPECT_LT((-(C_roll.transpose() * earth::gravity_n_mps2(9.81))).y(), 0.0);
}

TEST(Attitude, SkewIsTheCrossProduct) {
  const Eigen::Vector3d a(1, -2, 3), b(0.5, 4, -1);
  EXPECT_MAT_NEAR(skew(a) * b, a.cross(b), 1e-15);
}

TEST(Attitude, WrapAngles) {
  EXPECT_NEAR(wrap_two_pi(-0.1), 2 * units::kPi - 0.1, 1e-15);
  EXPECT_NEAR(wrap_two_pi(7.0), 7.0 - 2 * units::kPi, 1e-15);
  EXPECT_NEAR(wrap_pi(3.5), 3.5 - 2 * units::kPi, 1e-15);
  EXPECT_DOUBLE_EQ(wrap_pi(-units::kPi), units::kPi);
  // Just west of north is within [0, 2 pi): never 2 pi itself (a stored 360 deg).
  EXPECT_LT(wrap_two_pi(-1e-17), 2 * units::kPi);
  EXPECT_GE(wrap_two_pi(-1e-17), 0.0);
  EXPECT_EQ(wrap_two_pi(2 * units::kPi), 0.0);
}

TEST(Units, Conversions) {
  EXPECT_NEAR(units::radps_to_degph(earth::kRate_radps), 15.041067, 1e-6);
  EXPECT_NEAR(units::degph_to_radps(units::radps_to_degph(1.234)), 1.234, 1e-15);
  EXPECT_NEAR(units::mps2_to_ug(9.80665e-6), 1.0, 1e-12);
  EXPECT_NEAR(units::rad_to_arcsec(units::deg_to_rad(1.0)), 3600.0, 1e-9);
}

TEST(Result, CarriesValueOrErrorWithExitCode) {
  Result<int> ok = 3;
  ASSERT_TRUE(ok);
  EXPECT_EQ(*ok, 3);
  Result<int> bad = Error::bad_input("f.csv:3:2: bad");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().exit_code(), 2);
  EXPECT_EQ(Error::fault("x").exit_code(), 3);
  Status s = Status::success();
  EXPECT_TRUE(s);
}

}  // namespace
}  // namespace ratebench
