// Multi-position calibration: recovery of a known bias, scale factor and
// misalignment, orientation-free and with known orientations, in SI and in
// raw sensor units; the six-position closed form agrees with the fit.

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "ratebench/core/attitude.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers_sim/scenarios.h"
#include "ratebench/drivers_sim/truth.h"
#include "ratebench/estimation/multiposition.h"

namespace ratebench::estimation {
namespace {

using sim::Segment;
using units::deg_to_rad;

// Labelled segments of a simulated scenario, as the CSV pos column gives them.
std::vector<PositionSegment> segments_of(const sim::Scenario& sc, double rate_hz) {
  std::vector<PositionSegment> out;
  double t = 0.0;
  for (const Segment& s : sc.segments()) {
    auto p = parse_position_label(s.label);
    EXPECT_TRUE(p) << s.label;
    // Sample k (1-based) covers (t_{k-1}, t_k]; keep samples wholly inside.
    p->begin = static_cast<size_t>(std::ceil(t * rate_hz + 1e-9));
    p->end = static_cast<size_t>(std::floor((t + s.duration_s) * rate_hz + 1e-9));
    if (p->kind == PositionSegment::Kind::kStatic) {  // stay clear of the turns' ends
      p->begin += static_cast<size_t>(rate_hz * 0.5);
      p->end -= static_cast<size_t>(rate_hz * 0.5);
    }
    out.push_back(*p);
    t += s.duration_s;
  }
  return out;
}

// Raw units: accelerometer counts at 1000 per g, gyro in deg/s.
constexpr double kCountsPerMps2 = 1000.0 / 9.80665;
constexpr double kRawPerRadps = 180.0 / M_PI;

std::vector<ImuSample> to_raw(std::vector<ImuSample> s) {
  for (auto& x : s) {
    x.f_b_mps2 *= kCountsPerMps2;
    x.omega_b_radps *= kRawPerRadps;
  }
  return s;
}

TEST(ParsePositionLabel, AcceptsTheContractAndRejectsTheRest) {
  auto p = parse_position_label("+z@90");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->up_b, Eigen::Vector3d(0, 0, 1));
  EXPECT_DOUBLE_EQ(p->table_deg, 90.0);
  p = parse_position_label("-x");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->up_b, Eigen::Vector3d(-1, 0, 0));
  p = parse_position_label("rot:y:-360");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->kind, PositionSegment::Kind::kTurn);
  EXPECT_NEAR(p->turn_rad, -2 * M_PI, 1e-15);
  for (const char* bad : {"", "z", "+w", "+z@", "+z@abc", "rot:q:90", "rot:x:", "rot:x:0", "rot:x:9o", "up"}) {
    EXPECT_FALSE(parse_position_label(bad)) << bad;
  }
}

class OrientationFree : public ::testing::TestWithParam<bool> {};

TEST_P(OrientationFree, RecoversBiasAndMetricOfBothTriads) {
  const bool raw = GetParam();
  const double lat = deg_to_rad(45.0);
  const sim::Site site{lat};
  sim::ImuErrorModel m = sim::ImuErrorModel::tactical();
  m.accel.M << 2e-3, 1e-3, -2e-3, 0.5e-3, -1.5e-3, 1e-3, 2e-3, -1e-3, 3e-3;
  m.gyro.M << 1e-3, -2e-3, 1e-3, 1e-3, 2e-3, -1e-3, 0.5e-3, 1e-3, -1e-3;
  m.gyro.gm_sigma.setZero();
  m.accel.gm_sigma.setZero();
  const sim::Scenario sc = sim::tumble(24, 8.0, 3.0, 3, false);
  sim::ImuSimulator imu(site, sc, m, 100.0, 9);
  const Eigen::Vector3d ba = imu.accel_turn_on_bias(), bg = imu.gyro_turn_on_bias();
  auto s = imu.all();
  if (raw) s = to_raw(s);
  const double ka = raw ? kCountsPerMps2 : 1.0, kg = raw ? kRawPerRadps : 1.0;
  MultiposOptions o;
  o.g_mps2 = site.gravity_mps2();
  o.lat_rad = lat;
  o.detection.gyro_raw_per_radps = kg;  // the technician knows the nominal unit
  const auto r = multipos_orientation_free(s, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->statics.size(), 24u);
  const TriadCalibration& A = r->accel;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(A.bias[i], ka * ba[i], 4 * A.sigma_bias[i] + 1e-12) << i;
    EXPECT_LT(A.sigma_bias[i], ka * units::ug_to_mps2(30.0));
  }
  // Compare physical quantities: the metric T^T T is free of the frame choice.
  const Eigen::Matrix3d Ta_true = (Eigen::Matrix3d::Identity() + m.accel.M).inverse() / ka;
  const Eigen::Matrix3d metric_err = A.matrix.transpose() * A.matrix - Ta_true.transpose() * Ta_true;
  EXPECT_LT((metric_err / (1.0 / (ka * ka))).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT(units::mps2_to_ug(A.rms_residual / (raw ? 1.0 : 1.0)), 100.0);
  // The gyro matrix relative to the accelerometer frame: R maps the true body
  // frame to the calibrated one.
  ASSERT_TRUE(r->gyro.fitted) << (r->notes.empty() ? "" : r->notes.front());
  const Eigen::Matrix3d R = A.matrix * (Eigen::Matrix3d::Identity() + m.accel.M) * ka;
  EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-4);
  const Eigen::Matrix3d Tg_true = R * (Eigen::Matrix3d::Identity() + m.gyro.M).inverse() / kg;
  EXPECT_LT(((r->gyro.matrix - Tg_true) * kg).cwiseAbs().maxCoeff(), 1e-3);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r->gyro.bias[i] / kg, bg[i], units::degph_to_radps(0.5)) << i;
}

INSTANTIATE_TEST_SUITE_P(Units, OrientationFree, ::testing::Values(false, true),
                         [](const auto& p) { return p.param ? std::string("raw") : std::string("si"); });

TEST(OrientationFreeErrors, WhatTheDataCannotDetermineIsUndeterminedNotZero) {
  // No latitude: the earth rate cannot be told from the gyro bias, so the
  // bias is the static mean and its sigma is undetermined (NaN, null in JSON).
  const sim::Scenario sc = sim::tumble(12, 8.0, 3.0, 3, false);
  sim::ImuSimulator imu(sim::Site{0.7}, sc, sim::ImuErrorModel::tactical(), 100.0, 9);
  const auto r = multipos_orientation_free(imu.all(), {});
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_TRUE(r->gyro.fitted);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(std::isnan(r->gyro.sigma_bias[i])) << i;
    EXPECT_GT(r->accel.sigma_bias[i], 0.0) << i;  // the accelerometers are determined
  }
  EXPECT_TRUE(std::isfinite(r->gyro.sigma_matrix(0, 0)));
  bool said = false;
  for (const std::string& n : r->notes) said = said || n.find("sigma undetermined") != std::string::npos;
  EXPECT_TRUE(said);
}

TEST(OrientationFreeErrors, TooFewIntervalsSaysWhatToRecord) {
  const sim::Scenario sc = sim::tumble(5, 8.0, 3.0, 3, false);
  sim::ImuSimulator imu(sim::Site{0.7}, sc, sim::ImuErrorModel::tactical(), 100.0, 9);
  const auto s = imu.all();
  const auto r = multipos_orientation_free(s, {});
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("too few static intervals"), std::string::npos);
  EXPECT_NE(r.error().message.find("12+"), std::string::npos);
}

class KnownOrientations : public ::testing::TestWithParam<int> {};

TEST_P(KnownOrientations, RecoversCalibrationWithResiduals) {
  const int positions = GetParam();
  const double lat = deg_to_rad(47.92);
  const sim::Site site{lat};
  sim::ImuErrorModel m = sim::ImuErrorModel::mems();
  m.gyro.gm_sigma.setZero();
  m.accel.gm_sigma.setZero();
  const sim::Scenario sc = sim::tumble(positions, 10.0, 3.0, 11, true);
  sim::ImuSimulator imu(site, sc, m, 100.0, 5);
  const Eigen::Vector3d ba = imu.accel_turn_on_bias(), bg = imu.gyro_turn_on_bias();
  const auto s = to_raw(imu.all());
  const auto segs = segments_of(sc, 100.0);
  PositionsOptions o;
  o.g_mps2 = site.gravity_mps2();
  o.lat_rad = lat;
  const auto r = multipos_known_orientations(s, segs, o);
  ASSERT_TRUE(r) << r.error().message;
  const Eigen::Matrix3d Ta_true = (Eigen::Matrix3d::Identity() + m.accel.M).inverse() / kCountsPerMps2;
  EXPECT_LT(((r->accel.matrix - Ta_true) * kCountsPerMps2).cwiseAbs().maxCoeff(), 2e-4);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r->accel.bias[i] / kCountsPerMps2, ba[i], units::ug_to_mps2(100.0)) << i;
    EXPECT_NEAR(r->accel.bias[i], kCountsPerMps2 * ba[i], 5 * r->accel.sigma_bias[i]) << i;
  }
  EXPECT_EQ(r->segments.size(), segs.size());
  if (r->gyro.fitted) {
    const Eigen::Matrix3d Tg_true = (Eigen::Matrix3d::Identity() + m.gyro.M).inverse() / kRawPerRadps;
    EXPECT_LT(((r->gyro.matrix - Tg_true) * kRawPerRadps).cwiseAbs().maxCoeff(), 2e-3);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(r->gyro.bias[i] / kRawPerRadps, bg[i], units::degph_to_radps(20.0)) << i;
  }
  if (r->accel_six_position) {
    // The closed form and the least squares agree on the same data.
    EXPECT_LT(((r->accel_six_position->matrix - r->accel.matrix) * kCountsPerMps2).cwiseAbs().maxCoeff(), 5e-4);
  }
  ASSERT_TRUE(r->gyro_rate_test) << positions;
  for (int k = 0; k < 3; ++k) {
    // The classic rate-test scale factor agrees with the fit's diagonal and the truth.
    EXPECT_NEAR(r->gyro_rate_test->matrix(k, k) * kRawPerRadps, 1.0 / (1.0 + m.gyro.M(k, k)), 3e-3) << k;
    EXPECT_NEAR(r->gyro_rate_test->bias[k] / kRawPerRadps, bg[k], units::degph_to_radps(40.0)) << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Positions, KnownOrientations, ::testing::Values(12, 24, 40));

TEST(SixPosition, ClosedFormIsExactOnPerfectData) {
  sim::ImuErrorModel m;
  m.accel.bias = Eigen::Vector3d(0.01, -0.02, 0.03);
  m.accel.M << 1e-3, 2e-3, 0, -1e-3, 3e-3, 1e-3, 0, 2e-3, -2e-3;
  // Turns that visit all six faces; the labels follow from the attitude.
  std::vector<Segment> plan = {Segment::hold(5)};
  const std::pair<int, double> turns[] = {{0, 90}, {0, 90}, {0, 90}, {0, 90}, {1, 90}, {1, 180}};
  for (const auto& [a, deg] : turns) {
    plan.push_back(Segment::turn(3, Eigen::Vector3d::Unit(a), deg_to_rad(deg),
                                 std::string("rot:") + "xyz"[a] + ":" + std::to_string(static_cast<int>(deg))));
    plan.push_back(Segment::hold(5));
  }
  std::set<std::string> faces;
  Eigen::Matrix3d Ck = Eigen::Matrix3d::Identity();
  for (auto& seg : plan) {
    if (seg.kind == Segment::Kind::kTurn) {
      Ck = Ck * Eigen::AngleAxisd(seg.angle_rad, seg.axis_b).toRotationMatrix();
      continue;
    }
    seg.label = sim::up_label(Ck);
    faces.insert(seg.label);
  }
  ASSERT_EQ(faces.size(), 6u);
  sim::Scenario sc(Eigen::Matrix3d::Identity(), plan);
  const sim::Site site{0.8};
  sim::ImuSimulator imu(site, sc, m, 100.0, 1);
  const auto s = imu.all();
  const auto segs = segments_of(sc, 100.0);
  PositionsOptions o;
  o.g_mps2 = site.gravity_mps2();
  const auto r = multipos_known_orientations(s, segs, o);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_TRUE(r->accel_six_position);
  const Eigen::Matrix3d T_true = (Eigen::Matrix3d::Identity() + m.accel.M).inverse();
  EXPECT_LT((r->accel_six_position->matrix - T_true).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((r->accel_six_position->bias - m.accel.bias).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((r->accel.matrix - T_true).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT(r->accel.rms_residual, 1e-9);
}

}  // namespace
}  // namespace ratebench::estimation
