// Fine alignment: recovery of a known attitude, Monte Carlo error at the
// white-noise floor of docs/estimation.md, and reported sigmas that agree
// with the Monte Carlo spread.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "ratebench/core/attitude.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/fine_alignment.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench::estimation {
namespace {

using sim::Segment;
using units::deg_to_rad;
using units::degph_to_radps;

// A tactical-grade IMU with white noise only, and the filter told so.
sim::ImuErrorModel white_only() {
  sim::ImuErrorModel m = sim::ImuErrorModel::tactical();
  m.gyro.bias.setZero();
  m.accel.bias.setZero();
  m.gyro.turn_on_sigma.setZero();
  m.accel.turn_on_sigma.setZero();
  m.gyro.gm_sigma.setZero();
  m.accel.gm_sigma.setZero();
  m.gyro.M.setZero();
  m.accel.M.setZero();
  return m;
}

FineAlignmentOptions options_for(const sim::ImuErrorModel& m, double lat, const sim::Site& site) {
  FineAlignmentOptions o;
  o.lat_rad = lat;
  o.g_mps2 = site.gravity_mps2();
  o.gyro_arw_radpsqrts = m.gyro.white.x();
  o.accel_vrw_mpspsqrts = m.accel.white.x();
  o.gyro_bias_sigma_radps = std::max(m.gyro.turn_on_sigma.x(), 1e-12);
  o.accel_bias_sigma_mps2 = std::max(m.accel.turn_on_sigma.x(), 1e-12);
  o.gyro_gm_sigma_radps = std::max(m.gyro.gm_sigma.x(), 1e-12);
  o.accel_gm_sigma_mps2 = std::max(m.accel.gm_sigma.x(), 1e-12);
  o.gyro_gm_tau_s = m.gyro.gm_tau_s.x();
  o.accel_gm_tau_s = m.accel.gm_tau_s.x();
  o.adaptive = false;
  return o;
}

struct Case {
  double lat_deg, yaw_deg;
};
class FineAlignmentRecovery : public ::testing::TestWithParam<Case> {};

TEST_P(FineAlignmentRecovery, RecoversAttitudeWithinItsSigma) {
  const Case c = GetParam();
  const double lat = deg_to_rad(c.lat_deg);
  const sim::Site site{lat};
  sim::ImuErrorModel m = white_only();
  const EulerZyx truth{deg_to_rad(0.4), deg_to_rad(-0.3), deg_to_rad(c.yaw_deg)};
  sim::Scenario sc(dcm_from_euler(truth), {Segment::hold(600.0)});
  sim::ImuSimulator imu(site, sc, m, 100.0, 5);
  const auto s = imu.all();
  auto o = options_for(m, lat, site);
  o.adaptive = true;
  const auto r = fine_align(s, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->euler.roll_rad, truth.roll_rad, 4 * r->sigma_rad.x());
  EXPECT_NEAR(r->euler.pitch_rad, truth.pitch_rad, 4 * r->sigma_rad.y());
  EXPECT_NEAR(wrap_pi(r->euler.yaw_rad - truth.yaw_rad), 0.0, 4 * r->sigma_rad.z()) << c.lat_deg << " " << c.yaw_deg;
  EXPECT_LT(r->sigma_rad.z(), deg_to_rad(1.0));
  EXPECT_TRUE(r->gyrocompass_feasible);
  // The history: one point per second, sigma shrinking as the paper's Figs. 5.1-5.3 show.
  ASSERT_GT(r->history.size(), 500u);
  EXPECT_LT(r->history.back().sigma_filtered_rad.z(), 0.5 * r->history[50].sigma_filtered_rad.z());
  EXPECT_LE(r->history[100].sigma_smoothed_rad.z(), r->history[100].sigma_filtered_rad.z() * (1 + 1e-9));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, FineAlignmentRecovery,
    ::testing::Values(Case{47.92, 30.0}, Case{-33.0, 200.0}, Case{10.0, 300.0}, Case{60.0, 95.0}),
    [](const ::testing::TestParamInfo<Case>& p) {
      using testutil::param_name;
      std::string n = "lat";
      return n.append(param_name(p.param.lat_deg)).append("_yaw").append(param_name(p.param.yaw_deg));
    });

struct McStats {
  double rms_roll = 0, rms_yaw = 0, sig_roll = 0, sig_yaw = 0;
};

McStats monte_carlo(const sim::ImuErrorModel& m, double lat, double T, int runs, bool adaptive) {
  const sim::Site site{lat};
  const EulerZyx truth{deg_to_rad(0.2), deg_to_rad(0.1), deg_to_rad(123.0)};
  sim::Scenario sc(dcm_from_euler(truth), {Segment::hold(T)});
  McStats st;
  for (int k = 0; k < runs; ++k) {
    sim::ImuSimulator imu(site, sc, m, 50.0, 1000 + static_cast<uint64_t>(k));
    const auto s = imu.all();
    auto o = options_for(m, lat, site);
    o.adaptive = adaptive;
    const auto r = fine_align(s, o);
    EXPECT_TRUE(r) << r.error().message;
    if (!r) return st;
    st.rms_roll += std::pow(r->euler.roll_rad - truth.roll_rad, 2);
    st.rms_yaw += std::pow(wrap_pi(r->euler.yaw_rad - truth.yaw_rad), 2);
    st.sig_roll += r->sigma_rad.x() * r->sigma_rad.x();
    st.sig_yaw += r->sigma_rad.z() * r->sigma_rad.z();
  }
  st.rms_roll = std::sqrt(st.rms_roll / runs);
  st.rms_yaw = std::sqrt(st.rms_yaw / runs);
  st.sig_roll = std::sqrt(st.sig_roll / runs);
  st.sig_yaw = std::sqrt(st.sig_yaw / runs);
  return st;
}

TEST(FineAlignment, MonteCarloAtTheWhiteNoiseFloor) {
  const double lat = deg_to_rad(47.92), T = 300.0;
  const sim::ImuErrorModel m = white_only();
  const McStats st = monte_carlo(m, lat, T, 100, false);
  const double floor_yaw = m.gyro.white.x() / (std::sqrt(T) * earth::kRate_radps * std::cos(lat));
  const double floor_tilt = m.accel.white.x() / (std::sqrt(T) * sim::Site{lat}.gravity_mps2());
  std::printf(
      "fine alignment MC (white noise): yaw rms %.4f deg (sigma %.4f, floor %.4f); roll rms %.5f deg (sigma %.5f, "
      "floor %.5f)\n",
      units::rad_to_deg(st.rms_yaw), units::rad_to_deg(st.sig_yaw), units::rad_to_deg(floor_yaw),
      units::rad_to_deg(st.rms_roll), units::rad_to_deg(st.sig_roll), units::rad_to_deg(floor_tilt));
  EXPECT_LT(st.rms_yaw, 1.3 * floor_yaw);
  EXPECT_LT(st.rms_roll, 1.3 * floor_tilt);
  EXPECT_LT(st.rms_yaw / st.sig_yaw, 1.5);
  EXPECT_GT(st.rms_yaw / st.sig_yaw, 1 / 1.5);
  EXPECT_LT(st.rms_roll / st.sig_roll, 1.5);
  EXPECT_GT(st.rms_roll / st.sig_roll, 1 / 1.5);
}

TEST(FineAlignment, MonteCarloSigmaIsConsistentWithTurnOnBiases) {
  // Turn-on biases drawn from the priors the filter is given: the azimuth is
  // then limited by the east gyro bias (docs/estimation.md), and the filter
  // must say so in its sigma.
  const double lat = deg_to_rad(47.92);
  sim::ImuErrorModel m = white_only();
  m.gyro.turn_on_sigma.setConstant(degph_to_radps(0.05));
  m.accel.turn_on_sigma.setConstant(units::ug_to_mps2(50.0));
  const McStats st = monte_carlo(m, lat, 300.0, 100, true);
  std::printf("fine alignment MC (turn-on biases): yaw rms %.4f deg (sigma %.4f); roll rms %.5f deg (sigma %.5f)\n",
              units::rad_to_deg(st.rms_yaw), units::rad_to_deg(st.sig_yaw), units::rad_to_deg(st.rms_roll),
              units::rad_to_deg(st.sig_roll));
  EXPECT_LT(st.rms_yaw / st.sig_yaw, 1.5);
  EXPECT_GT(st.rms_yaw / st.sig_yaw, 1 / 1.5);
  EXPECT_LT(st.rms_roll / st.sig_roll, 1.5);
  EXPECT_GT(st.rms_roll / st.sig_roll, 1 / 1.5);
}

TEST(FineAlignment, MemsCannotGyrocompassAndSaysSo) {
  const double lat = deg_to_rad(45.0);
  const sim::ImuErrorModel m = sim::ImuErrorModel::mems();
  sim::Scenario sc(Eigen::Matrix3d::Identity(), {Segment::hold(120.0)});
  sim::ImuSimulator imu(sim::Site{lat}, sc, m, 100.0, 3);
  const auto s = imu.all();
  FineAlignmentOptions o;
  o.lat_rad = lat;
  o.gyro_bias_sigma_radps = degph_to_radps(30.0);
  o.accel_bias_sigma_mps2 = units::ug_to_mps2(2000.0);
  const auto r = fine_align(s, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->gyrocompass_feasible);
  EXPECT_GT(r->sigma_rad.z(), deg_to_rad(20.0));
  EXPECT_NEAR(r->euler.roll_rad, 0.0, deg_to_rad(0.5));  // leveling still works
}

TEST(FineAlignment, RejectsShortRecords) {
  sim::Scenario sc(Eigen::Matrix3d::Identity(), {Segment::hold(5.0)});
  sim::ImuSimulator imu(sim::Site{0.5}, sc, sim::ImuErrorModel::tactical(), 100.0, 3);
  const auto s = imu.all();
  FineAlignmentOptions o;
  o.lat_rad = 0.5;
  const auto r = fine_align(s, o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("too short"), std::string::npos);
}

}  // namespace
}  // namespace ratebench::estimation
