// Known-orientation calibration (analyze positions): every reported sigma
// against the truth over 100+ Monte Carlo runs. The simulator here is the
// test's own: earth rate, local gravity, the table's rotations, white noise,
// Gauss-Markov drift, turn-on biases, misalignment, the table's positioning
// error and its encoder are written out below, not taken from core/earth.h,
// the sim driver or the estimator's error model.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "ratebench/estimation/multiposition.h"

namespace ratebench::estimation {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kEarthRate = 7.2921150e-5;  // rad/s, WGS-84
constexpr double kDeg = kPi / 180.0;
constexpr double kDegPerHour = kDeg / 3600.0;  // rad/s
constexpr double kMicroG = 9.80665e-6;         // m/s^2

// WGS-84 normal gravity (Somigliana), m/s^2.
double local_gravity(double lat) {
  const double s2 = std::sin(lat) * std::sin(lat);
  return 9.7803253359 * (1.0 + 0.00193185265241 * s2) / std::sqrt(1.0 - 0.00669437999013 * s2);
}

// Rodrigues: rotation by `angle` about the unit `axis`.
Eigen::Matrix3d rodrigues(const Eigen::Vector3d& axis, double angle) {
  Eigen::Matrix3d K;
  K << 0, -axis.z(), axis.y(), axis.z(), 0, -axis.x(), -axis.y(), axis.x(), 0;
  return Eigen::Matrix3d::Identity() * std::cos(angle) + std::sin(angle) * K +
         (1.0 - std::cos(angle)) * axis * axis.transpose();
}

struct Step {
  int axis = -1;  // -1: hold; 0, 1, 2: a turn about body x, y, z
  double deg = 0.0;
  int samples = 0;
};

struct Grade {
  double arw_radpsqrts, gyro_bias_sigma, gyro_gm_sigma, gyro_gm_tau_s;
  double vrw_mpspsqrts, accel_bias_sigma, accel_gm_sigma, accel_gm_tau_s;
  double table_sigma_rad, encoder_sigma_rad;
};

struct Record {
  std::vector<ImuSample> samples;
  std::vector<double> table_deg;
  std::vector<PositionSegment> segments;
  Eigen::Vector3d gyro_bias, accel_bias;  // turn-on bias plus the drift's mean over the record
};

// One record of the plan: body starts with z up and x at `heading`.
Record simulate(const std::vector<Step>& plan, const Grade& gr, const Eigen::Matrix3d& Mg, const Eigen::Matrix3d& Ma,
                double lat, double heading, double rate_hz, std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  const double dt = 1.0 / rate_hz, g = local_gravity(lat);
  const Eigen::Vector3d omega_n(kEarthRate * std::cos(lat), 0.0, -kEarthRate * std::sin(lat));
  const Eigen::Vector3d gravity_n(0.0, 0.0, g);
  Eigen::Matrix3d C;  // C_n_b: columns are the body axes in NED
  C.col(0) = Eigen::Vector3d(std::cos(heading), std::sin(heading), 0.0);
  C.col(2) = Eigen::Vector3d(0.0, 0.0, -1.0);
  C.col(1) = C.col(2).cross(C.col(0));
  Record run;
  Eigen::Vector3d bg, ba, mg, ma;
  for (int i = 0; i < 3; ++i) {
    bg[i] = gr.gyro_bias_sigma * n01(rng);
    ba[i] = gr.accel_bias_sigma * n01(rng);
    mg[i] = gr.gyro_gm_sigma * n01(rng);
    ma[i] = gr.accel_gm_sigma * n01(rng);
  }
  const double fg = std::exp(-dt / gr.gyro_gm_tau_s), fa = std::exp(-dt / gr.accel_gm_tau_s);
  Eigen::Vector3d mg_sum = Eigen::Vector3d::Zero(), ma_sum = Eigen::Vector3d::Zero();
  double table = 0.0;  // true table angle, deg
  const auto sample = [&](const Eigen::Vector3d& dtheta_b, const Eigen::Matrix3d& C_end) {
    ImuSample s;
    s.t_s = static_cast<double>(run.samples.size() + 1) * dt;
    for (int i = 0; i < 3; ++i) {
      mg[i] = fg * mg[i] + gr.gyro_gm_sigma * std::sqrt(1.0 - fg * fg) * n01(rng);
      ma[i] = fa * ma[i] + gr.accel_gm_sigma * std::sqrt(1.0 - fa * fa) * n01(rng);
    }
    Eigen::Vector3d wn, an;
    for (int i = 0; i < 3; ++i) wn[i] = gr.arw_radpsqrts / std::sqrt(dt) * n01(rng);
    for (int i = 0; i < 3; ++i) an[i] = gr.vrw_mpspsqrts / std::sqrt(dt) * n01(rng);
    s.omega_b_radps = (Eigen::Matrix3d::Identity() + Mg) * (dtheta_b / dt) + bg + mg + wn;
    s.f_b_mps2 = (Eigen::Matrix3d::Identity() + Ma) * (C_end.transpose() * -gravity_n) + ba + ma + an;
    mg_sum += mg;
    ma_sum += ma;
    run.samples.push_back(s);
    run.table_deg.push_back(table + gr.encoder_sigma_rad / kDeg * n01(rng));
  };
  for (const Step& st : plan) {
    PositionSegment seg;
    seg.begin = run.samples.size();
    if (st.axis < 0) {
      const Eigen::Vector3d up_b = C.transpose() * Eigen::Vector3d(0, 0, -1);
      Eigen::Index k = 0;
      up_b.cwiseAbs().maxCoeff(&k);
      seg.up_b = Eigen::Vector3d::Zero();
      seg.up_b[k] = up_b[k] > 0 ? 1.0 : -1.0;
      seg.label = std::string(up_b[k] > 0 ? "+" : "-") + "xyz"[k];
      for (int k2 = 0; k2 < st.samples; ++k2) sample(C.transpose() * omega_n * dt, C);
    } else {
      const Eigen::Vector3d axis = Eigen::Vector3d::Unit(st.axis);
      // The table turns a little more or less than commanded; the label keeps the command.
      const double A = st.deg * kDeg + gr.table_sigma_rad * n01(rng);
      const double T = st.samples * dt;
      // theta(tau) = A (tau/T - sin(2 pi tau/T) / (2 pi)): rate zero at both ends.
      const auto theta = [&](double tau) { return A * (tau / T - std::sin(2 * kPi * tau / T) / (2 * kPi)); };
      const Eigen::Matrix3d C0 = C;
      const double table_sign = st.axis == 1 ? -1.0 : 1.0;  // the y turns' table axis points along -y
      const double table0 = table;
      seg.kind = PositionSegment::Kind::kTurn;
      seg.turn_axis_b = axis;
      seg.turn_rad = st.deg * kDeg;
      seg.label = std::string("rot:") + "xyz"[st.axis] + ":" + std::to_string(static_cast<int>(st.deg));
      for (int k2 = 0; k2 < st.samples; ++k2) {
        const double t0 = k2 * dt, t1 = (k2 + 1) * dt, tm = 0.5 * (t0 + t1);
        // Body rate = turn + earth (at mid-sample; its change over dt is far below the noise).
        const Eigen::Matrix3d Cm = C0 * rodrigues(axis, theta(tm));
        const Eigen::Vector3d dtheta = axis * (theta(t1) - theta(t0)) + Cm.transpose() * omega_n * dt;
        C = C0 * rodrigues(axis, theta(t1));
        table = table0 + table_sign * theta(t1) / kDeg;
        sample(dtheta, C);
      }
      seg.end = run.samples.size();
      run.segments.push_back(seg);
      // Settling (unlabelled): the table takes out its error back to the
      // commanded angle, so positions are exact and turn errors independent.
      const double back = st.deg * kDeg - A;
      const int settle = static_cast<int>(rate_hz);
      const Eigen::Matrix3d C1 = C;
      const double table1 = table;
      for (int k2 = 0; k2 < settle; ++k2) {
        const double f0 = static_cast<double>(k2) / settle, f1 = static_cast<double>(k2 + 1) / settle;
        const Eigen::Matrix3d Cm = C1 * rodrigues(axis, back * 0.5 * (f0 + f1));
        const Eigen::Vector3d dtheta = axis * back * (f1 - f0) + Cm.transpose() * omega_n * dt;
        C = C1 * rodrigues(axis, back * f1);
        table = table1 + table_sign * back * f1 / kDeg;
        sample(dtheta, C);
      }
      continue;
    }
    seg.end = run.samples.size();
    run.segments.push_back(seg);
  }
  const double n = static_cast<double>(run.samples.size());
  run.gyro_bias = bg + mg_sum / n;
  run.accel_bias = ba + ma_sum / n;
  return run;
}

// Every face, turns both ways about every axis, about vertical and
// horizontal axes: 18 positions, 17 turns.
std::vector<Step> tumble_plan(double rate_hz) {
  const int hold = static_cast<int>(10 * rate_hz);
  const std::pair<int, double> turns[] = {{0, 90},   {0, 90},  {0, 90},  {0, 90}, {1, 90}, {2, 90},
                                          {2, -90},  {1, 180}, {2, -90}, {2, 90}, {1, 90}, {2, 180},
                                          {2, -180}, {0, -90}, {1, -90}, {1, 90}, {0, 90}};
  std::vector<Step> plan = {{-1, 0, hold}};
  for (const auto& [axis, deg] : turns) {
    plan.push_back({axis, deg, static_cast<int>((std::abs(deg) > 100 ? 4.0 : 3.0) * rate_hz)});
    plan.push_back({-1, 0, hold});
  }
  return plan;
}

struct Stats {
  double ss = 0.0, sigma = 0.0;
  int n = 0;
  void add(double err, double sig) {
    ss += err * err;
    sigma += sig;
    ++n;
  }
  double ratio() const { return std::sqrt(ss / n) / (sigma / n); }
};

// Without the heading the fit estimates it (a multi-position gyrocompass)
// jointly with the gyro calibration: its estimate and sigma are held too.
struct Case {
  const char* name;
  bool heading_known, encoder;
};

class PositionsMonteCarlo : public ::testing::TestWithParam<Case> {};

// RMS error / mean reported sigma within 0.8-1.25 for every bias, scale
// factor and misalignment of both triads, and the full covariance's
// Mahalanobis distance has its chi-square mean (12 per triad).
TEST_P(PositionsMonteCarlo, EverySigmaMatchesItsError) {
  const Case c = GetParam();
  const double lat = 47.92 * kDeg, rate_hz = 50.0;
  const Grade gr{0.15 * kDeg / 60.0, 10 * kDegPerHour, 1.0 * kDegPerHour, 300.0,
                 50e-6 * 9.80665,    300 * kMicroG,    30 * kMicroG,      300.0,
                 0.01 * kDeg,        0.001 * kDeg};
  Eigen::Matrix3d Mg, Ma;
  Mg << 1.5e-3, 1.0e-3, -0.8e-3, -0.6e-3, -1.2e-3, 0.9e-3, 0.7e-3, -1.1e-3, 0.5e-3;
  Ma << 2e-4, -1e-4, 1.5e-4, 0.8e-4, -3e-4, -1.2e-4, -0.6e-4, 1.1e-4, 1e-4;
  const std::vector<Step> plan = tumble_plan(rate_hz);
  std::mt19937_64 rng(c.heading_known ? 1414 : 2828);
  std::uniform_real_distribution<double> any_heading(0.0, 2 * kPi);
  const int runs = 100;
  Stats g_bias[3], g_mat[3][3], a_bias[3], a_mat[3][3];
  Stats heading_stats;
  double g_chi2 = 0.0, a_chi2 = 0.0;
  Eigen::Vector3d g_extra = Eigen::Vector3d::Zero(), a_extra = Eigen::Vector3d::Zero();
  for (int run = 0; run < runs; ++run) {
    const double heading = any_heading(rng);
    const Record r = simulate(plan, gr, Mg, Ma, lat, heading, rate_hz, rng);
    PositionsOptions o;
    o.g_mps2 = local_gravity(lat);
    o.lat_rad = lat;
    if (c.heading_known) o.heading_rad = heading;
    o.label_turn_sigma_rad = gr.table_sigma_rad;
    o.encoder_sigma_rad = gr.encoder_sigma_rad;
    const auto res = multipos_known_orientations(
        r.samples, r.segments, o, c.encoder ? std::span<const double>(r.table_deg) : std::span<const double>());
    ASSERT_TRUE(res) << res.error().message;
    ASSERT_TRUE(res->gyro.fitted);
    ASSERT_TRUE(res->gyro.covariance && res->accel.covariance);
    EXPECT_EQ(res->turns_from_encoder, c.encoder ? 17u : 0u);
    EXPECT_EQ(res->segments_with_orientation, r.segments.size());
    ASSERT_EQ(res->headings.size(), 1u);
    const ChainHeading& h = res->headings[0];
    if (c.heading_known) {
      EXPECT_EQ(h.source, ChainHeading::Source::kGiven);
      EXPECT_TRUE(std::isnan(h.sigma_heading_rad));
    } else {
      ASSERT_EQ(h.source, ChainHeading::Source::kEstimated) << h.why;
      heading_stats.add(std::remainder(h.heading_rad - heading, 2 * kPi), h.sigma_heading_rad);
    }
    const auto check = [](const TriadCalibration& cal, const Eigen::Vector3d& bias, const Eigen::Matrix3d& M, Stats* sb,
                          Stats(*sm)[3], double& chi2) {
      const Eigen::Matrix3d K = cal.error_matrix();  // raw = (I + K) si
      Eigen::Matrix<double, 12, 1> e;
      for (int i = 0; i < 3; ++i) {
        sb[i].add(cal.bias[i] - bias[i], cal.sigma_bias[i]);
        e[i] = cal.bias[i] - bias[i];
        for (int j = 0; j < 3; ++j) sm[i][j].add(K(i, j) - M(i, j), cal.sigma_matrix(i, j));
      }
      const Eigen::Matrix3d T_true = (Eigen::Matrix3d::Identity() + M).inverse();
      for (int k = 0; k < 9; ++k) e[3 + k] = cal.matrix(k / 3, k % 3) - T_true(k / 3, k % 3);
      chi2 += e.dot(cal.covariance->ldlt().solve(e));
    };
    g_extra += res->gyro_extra_sigma_radps / runs;
    a_extra += res->accel_extra_sigma_mps2 / runs;
    check(res->gyro, r.gyro_bias, Mg, g_bias, g_mat, g_chi2);
    check(res->accel, r.accel_bias, Ma, a_bias, a_mat, a_chi2);
  }
  const auto report = [](const char* what, Stats* sb, Stats(*sm)[3], double unit_bias, const char* ub) {
    for (int i = 0; i < 3; ++i) {
      std::printf("%s bias %c: rms %.4g %s, mean sigma %.4g, ratio %.3f\n", what, "xyz"[i],
                  std::sqrt(sb[i].ss / sb[i].n) / unit_bias, ub, sb[i].sigma / sb[i].n / unit_bias, sb[i].ratio());
      EXPECT_GT(sb[i].ratio(), 0.8) << what << " bias " << i;
      EXPECT_LT(sb[i].ratio(), 1.25) << what << " bias " << i;
    }
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        std::printf("%s K%d%d: rms %.4g ppm, mean sigma %.4g ppm, ratio %.3f\n", what, i, j,
                    1e6 * std::sqrt(sm[i][j].ss / sm[i][j].n), 1e6 * sm[i][j].sigma / sm[i][j].n, sm[i][j].ratio());
        EXPECT_GT(sm[i][j].ratio(), 0.8) << what << " K " << i << j;
        EXPECT_LT(sm[i][j].ratio(), 1.25) << what << " K " << i << j;
      }
    }
  };
  std::printf("case %s, %d runs; mean extra scatter: gyro %.3g %.3g %.3g deg/h, accel %.3g %.3g %.3g ug\n", c.name,
              runs, g_extra.x() / kDegPerHour, g_extra.y() / kDegPerHour, g_extra.z() / kDegPerHour,
              a_extra.x() / kMicroG, a_extra.y() / kMicroG, a_extra.z() / kMicroG);
  report("gyro", g_bias, g_mat, kDegPerHour, "deg/h");
  report("accel", a_bias, a_mat, kMicroG, "ug");
  // Mean of chi^2 with 12 degrees of freedom over the runs: 12, sd sqrt(24 / runs).
  const double sd = std::sqrt(24.0 / runs);
  std::printf("mean Mahalanobis^2: gyro %.2f, accel %.2f (12 +- %.2f)\n", g_chi2 / runs, a_chi2 / runs, sd);
  EXPECT_NEAR(g_chi2 / runs, 12.0, 4 * sd);
  EXPECT_NEAR(a_chi2 / runs, 12.0, 4 * sd);
  if (!c.heading_known) {
    std::printf("heading: rms %.3g deg, mean sigma %.3g deg, ratio %.3f\n", std::sqrt(heading_stats.ss / runs) / kDeg,
                heading_stats.sigma / runs / kDeg, heading_stats.ratio());
    EXPECT_GT(heading_stats.ratio(), 0.8);
    EXPECT_LT(heading_stats.ratio(), 1.25);
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, PositionsMonteCarlo,
                         ::testing::Values(Case{"heading_and_encoder", true, true}, Case{"heading_labels", true, false},
                                           Case{"labels_only", false, false}, Case{"encoder_only", false, true}),
                         [](const auto& p) { return std::string(p.param.name); });

// The encoder's angle must agree with the label (within 5 deg): a turn
// labelled 90 deg that the table made 180 is an error, not a fit.
TEST(PositionsEncoder, AnEncoderThatDisagreesWithTheLabelIsAnError) {
  std::mt19937_64 rng(7);
  const Grade gr{0.15 * kDeg / 60.0, 0, 0, 300.0, 50e-6, 0, 0, 300.0, 0.0, 0.001 * kDeg};
  const double lat = 0.8;
  Record r = simulate(tumble_plan(50.0), gr, Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero(), lat, 0.3, 50.0, rng);
  PositionsOptions o;
  o.g_mps2 = local_gravity(lat);
  o.lat_rad = lat;
  o.heading_rad = 0.3;
  const auto ok = multipos_known_orientations(r.samples, r.segments, o, r.table_deg);
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(ok->turns_from_encoder, 17u);
  EXPECT_EQ(ok->segments_with_orientation, r.segments.size());
  // Perfect scale and no misalignment: the fit finds them within 5 sigma.
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      EXPECT_NEAR(ok->gyro.matrix(i, j), i == j ? 1.0 : 0.0, 5 * ok->gyro.sigma_matrix(i, j)) << i << j;
  const PositionSegment& turn = r.segments[1];
  ASSERT_EQ(turn.kind, PositionSegment::Kind::kTurn);
  for (size_t k = turn.begin; k < r.table_deg.size(); ++k)
    r.table_deg[k] += 90.0 * std::min(1.0, static_cast<double>(k - turn.begin) / 10.0);
  const auto bad = multipos_known_orientations(r.samples, r.segments, o, r.table_deg);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("encoder"), std::string::npos) << bad.error().message;
}

}  // namespace
}  // namespace ratebench::estimation

namespace ratebench::estimation {
namespace {

// A remount (here: a turn the labels leave out) breaks the orientation
// chain: the second chain's heading is estimated from the data, the first
// keeps the given one, and every segment still has its orientation.
TEST(PositionsHeading, ABrokenChainEstimatesTheNextHeading) {
  std::mt19937_64 rng(99);
  const Grade gr{0.15 * kDeg / 60.0, 10 * kDegPerHour, 0, 300.0, 50e-6 * 9.80665, 300 * kMicroG, 0, 300.0,
                 0.01 * kDeg,        0.001 * kDeg};
  const double lat = 0.8, heading = 1.1;
  Record r = simulate(tumble_plan(50.0), gr, Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero(), lat, heading, 50.0, rng);
  ASSERT_EQ(r.segments[1].kind, PositionSegment::Kind::kTurn);
  ASSERT_EQ(r.segments[1].turn_axis_b, Eigen::Vector3d::UnitX());
  std::vector<PositionSegment> segs = r.segments;
  segs.erase(segs.begin() + 1);  // the first turn (about x, horizontal: x keeps its heading) unlabelled
  PositionsOptions o;
  o.g_mps2 = local_gravity(lat);
  o.lat_rad = lat;
  o.heading_rad = heading;
  const auto res = multipos_known_orientations(r.samples, segs, o, r.table_deg);
  ASSERT_TRUE(res) << res.error().message;
  ASSERT_TRUE(res->gyro.fitted);
  ASSERT_EQ(res->headings.size(), 2u);
  EXPECT_EQ(res->headings[0].source, ChainHeading::Source::kGiven);
  EXPECT_EQ(res->headings[0].segments, 1u);
  const ChainHeading& h = res->headings[1];
  ASSERT_EQ(h.source, ChainHeading::Source::kEstimated) << h.why;
  EXPECT_EQ(h.first_label, segs[1].label);
  EXPECT_LT(std::abs(std::remainder(h.heading_rad - heading, 2 * kPi)), 4.5 * h.sigma_heading_rad)
      << h.heading_rad << " sigma " << h.sigma_heading_rad;
  EXPECT_EQ(res->segments_with_orientation, segs.size());
}

// A unit too noisy to gyrocompass: the heading is undetermined (NaN, with
// the reason), never a sigma of 0, and the gyro fit falls back to the
// vertical earth rate with finite, positive sigmas.
TEST(PositionsHeading, AHeadingTheNoiseHidesIsUndetermined) {
  std::mt19937_64 rng(5);
  const Grade gr{3.0 * kDeg / 60.0, 30 * kDegPerHour, 0, 300.0, 150e-6 * 9.80665, 2000 * kMicroG, 0, 300.0,
                 0.01 * kDeg,       0.001 * kDeg};
  const double lat = 0.8;
  const Record r =
      simulate(tumble_plan(50.0), gr, Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero(), lat, 2.0, 50.0, rng);
  PositionsOptions o;
  o.g_mps2 = local_gravity(lat);
  o.lat_rad = lat;
  const auto res = multipos_known_orientations(r.samples, r.segments, o, r.table_deg);
  ASSERT_TRUE(res) << res.error().message;
  ASSERT_TRUE(res->gyro.fitted);
  ASSERT_EQ(res->headings.size(), 1u);
  const ChainHeading& h = res->headings[0];
  EXPECT_EQ(h.source, ChainHeading::Source::kUndetermined);
  EXPECT_TRUE(std::isnan(h.heading_rad) && std::isnan(h.sigma_heading_rad));
  EXPECT_NE(h.why.find("undetermined"), std::string::npos) << h.why;
  EXPECT_EQ(res->segments_with_orientation, 0u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(res->gyro.sigma_bias[i], 0.0);
    EXPECT_NEAR(res->gyro.bias[i], r.gyro_bias[i], 5 * res->gyro.sigma_bias[i]) << i;
  }
}

}  // namespace
}  // namespace ratebench::estimation
