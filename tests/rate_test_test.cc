// The per-axis rate test against an independent simulator written here: its
// own earth rate and rotations, its own table and its own gyros.
//
// Table: the procedure's sequence per axis (+-10, +-30, +-50 deg/s, 20 s
// records, 2 s settling and the acceleration between them); it turns 200 ppm
// fast, which its encoder reports, and its rate wanders (a Gauss-Markov rate
// error, tau 0.05 s, 2e-5 of the rate rms), which the gyro sees. Its readings
// at 4 Hz sample that wander and add their own readout noise (1e-3 deg/s
// rms); the estimator is told their mean and its sigma, their scatter over
// sqrt(n) (exact for the readout noise; for a wander faster than the
// readings an upper bound, since the gyro's mean shares part of it).
// Unit: mounted on the plate with a small rotation (1 mrad rms per axis);
// each gyro's input axis is tilted from its body axis by the off-diagonal of
// I + M (the cross-axis coupling, about 0.5-2 mrad), so it senses
// u = (row a of I + M) w_b / K, K = |row a| its scale factor along the input
// axis, and reads
//   y = b + b_on + d(t) + K u + a |u| + c2 u^2 + c3 u^3 + white
// with a fixed bias b, a turn-on bias b_on, a first-order Gauss-Markov drift
// d, asymmetry a and a nonlinearity (x^2 and x^3 terms). Figures at tactical
// and MEMS grade (the latter with a larger nonlinearity, so that the worst
// rate still stands clear of the next).
//
// Truth. x_i is the true mean input about the table's axis (the table's rate
// and the earth's rate along its axis); y0_i the record's mean noise- and
// drift-free output. The least-squares fit estimates the projection of y0 on
// [1, x, |x|]: its slope S is the gyro's sensitivity to a rate about the
// table's axis, K cos(theta), theta the angle from the input axis to the
// table's axis. IEEE Std 1293 / 952's scale factor is K, along the input
// axis: the cross-coupling tilts the input axis and so lowers S by about
// K theta^2 / 2 (printed: about 3 ppm rms at the tactical figures, 7-8 ppm
// at the MEMS ones); with the mounting it also takes up the table's rate
// across the body axis (M_ab u_b[b], order 1e-6), which is in S as well. No
// rate about one table axis separates these from the scale factor (a
// calibration over several axes does). The asymmetry
// and nonlinearity of the projection are ratios, unchanged by cos(theta).
// The bias truth is the projection's intercept (b + b_on, and the earth's
// rate across the axis seen through theta, under 0.05 deg/h) plus the
// drift's mean over the axis's records: the bias averaged over them.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "ratebench/estimation/rate_test.h"
#include "ratebench/testutil/monte_carlo.h"

namespace ratebench::estimation {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kOmegaEarth = 7.2921150e-5;  // rad/s, WGS-84
constexpr double kDegph = kDeg / 3600.0;

Eigen::Matrix3d rot_x(double a) {
  Eigen::Matrix3d m;
  m << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return m;
}
Eigen::Matrix3d rot_z(double a) {
  Eigen::Matrix3d m;
  m << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return m;
}
// A small rotation: the exponential of [phi x], to first order plus the
// second-order term (enough at milliradians).
Eigen::Matrix3d small_rotation(const Eigen::Vector3d& phi) {
  Eigen::Matrix3d k;
  k << 0, -phi.z(), phi.y(), phi.z(), 0, -phi.x(), -phi.y(), phi.x(), 0;
  return Eigen::Matrix3d::Identity() + k + 0.5 * k * k;
}

// One gyro's response to the rate u along its input axis: K u + a |u| + c2 u^2 + c3 u^3.
struct GyroAxisTruth {
  double K, a, c2, c3;
  double out(double u) const { return K * u + a * std::abs(u) + c2 * u * u + c3 * u * u * u; }
};

struct Presented {
  int body_axis;   // 0 x, 1 y, 2 z
  int table_axis;  // 0 inner (about the plate's z), 1 outer (about the base's x)
  double inner_deg, outer_deg;
  double accel_degps2;  // the procedure's acceleration between rates
};

struct Grade {
  const char* name;
  double arw_degpsqrth, bias_degph, turn_on_degph, gm_sigma_degph, gm_tau_s;
  double scale_sigma, asymmetry_sigma, nonlinearity_gain, cross_axis_sigma;
};

// What the estimator is told per record.
struct Told {
  std::vector<double> samples;
  double table_mean_radps, table_sigma_radps, t0_s, t1_s;
};

void monte_carlo(const Grade& grade, uint64_t seed) {
  std::mt19937_64 rng(testutil::mc_seed(seed));
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double lat = 48.1 * kDeg;
  const Eigen::Vector3d w_ie_n(kOmegaEarth * std::cos(lat), 0.0, -kOmegaEarth * std::sin(lat));
  const std::vector<double> rates_degps{10, -10, 30, -30, 50, -50};
  const double rate_hz = 100.0, dt = 1.0 / rate_hz, dwell_s = 20.0, settle_s = 2.0;
  const int per_record = static_cast<int>(dwell_s * rate_hz), reading_every = 25;  // table read at 4 Hz
  const double arw = grade.arw_degpsqrth * kDeg / 60.0;                            // rad/sqrt(s)
  const double table_rate_error = 2e-4, wander = 2e-5, wander_tau_s = 0.05, readout_radps = 1e-3 * kDeg;
  const double mounting_sigma_rad = 1e-3;
  // z by the inner axis (vertical); x by the tilt axis at inner 0; y by the tilt axis at inner -90 deg.
  const Presented axes[3] = {{0, 1, 0.0, 0.0, 30.0}, {1, 1, -90.0, 0.0, 30.0}, {2, 0, 0.0, 0.0, 50.0}};
  const int runs = 200;
  const char* names[4] = {"scale factor", "asymmetry", "nonlinearity", "bias"};
  const double units[4] = {1e-6, 1e-6, 1e-6, kDegph};
  const char* unit_names[4] = {"ppm", "ppm", "ppm", "deg/h"};
  // The estimator with the table's sigma and the drift figures, and without (the white noise only).
  testutil::SigmaTally tally[3][4], white_only[3][4];
  double ieee_gap2[3] = {0, 0, 0};
  RotationNoise figures;
  figures.gm_sigma_radps.setConstant(grade.gm_sigma_degph * kDegph);
  figures.gm_tau_s.setConstant(grade.gm_tau_s);
  const double wander_phi = std::exp(-dt / wander_tau_s), wander_q = std::sqrt(1.0 - wander_phi * wander_phi);
  const double gm_sigma = grade.gm_sigma_degph * kDegph;
  for (int run = 0; run < runs; ++run) {
    const double heading = 2.0 * kPi * u01(rng);
    const Eigen::Matrix3d C_plate_b =
        small_rotation(mounting_sigma_rad * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)));
    Eigen::Matrix3d IM = Eigen::Matrix3d::Identity();  // I + M
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) IM(i, j) += i == j ? grade.scale_sigma * n01(rng) : grade.cross_axis_sigma * n01(rng);
    }
    for (const Presented& p : axes) {
      const int a = p.body_axis;
      const double K = IM.row(a).norm();
      const Eigen::Vector3d ia_b = IM.row(a).transpose() / K;  // the input axis in body axes
      const GyroAxisTruth g{K, grade.asymmetry_sigma * n01(rng),
                            (a == 1 ? -250e-6 : 250e-6) / (50 * kDeg) * grade.nonlinearity_gain,
                            400e-6 / std::pow(50 * kDeg, 2) * grade.nonlinearity_gain};
      const double bias = (grade.bias_degph * n01(rng) + grade.turn_on_degph * n01(rng)) * kDegph;
      double drift = gm_sigma * n01(rng);  // stationary at the axis's first record
      const double gm_phi = std::exp(-dt / grade.gm_tau_s), gm_q = gm_sigma * std::sqrt(1.0 - gm_phi * gm_phi);
      // The table's axis in plate and NED axes, and in body axes.
      const Eigen::Vector3d u_plate =
          p.table_axis == 0 ? Eigen::Vector3d::UnitZ()
                            : Eigen::Vector3d(rot_z(p.inner_deg * kDeg).transpose() * Eigen::Vector3d::UnitX());
      const Eigen::Vector3d u_b = C_plate_b.transpose() * u_plate;
      ieee_gap2[a] += std::pow(IM.row(a).dot(u_b) - K, 2);
      std::vector<Told> told;
      std::vector<double> x_true, y0, drift_mean;
      double t = 0.0, prev_degps = 0.0;
      for (double r : rates_degps) {
        // Between records: the acceleration to the new rate and the settling; the drift goes on.
        const double gap_s = std::abs(r - prev_degps) / p.accel_degps2 + settle_s;
        prev_degps = r;
        const double phi_gap = std::exp(-gap_s / grade.gm_tau_s);
        drift = phi_gap * drift + gm_sigma * std::sqrt(1.0 - phi_gap * phi_gap) * n01(rng);
        t += gap_s;
        const double commanded = r * kDeg, nominal = commanded * (1.0 + table_rate_error);
        Told rec{{}, 0.0, 0.0, t, t + dwell_s};
        double e_wander = wander * std::abs(commanded) * n01(rng), turned = 0.0;
        double x_sum = 0.0, y0_sum = 0.0, d_sum = 0.0, rd_sum = 0.0, rd2_sum = 0.0;
        int readings = 0;
        for (int k = 0; k < per_record; ++k) {
          const double actual = nominal + e_wander;
          const double inner = p.inner_deg * kDeg + (p.table_axis == 0 ? turned : 0.0);
          const double outer = p.outer_deg * kDeg + (p.table_axis == 1 ? turned : 0.0);
          const Eigen::Matrix3d C_n_plate = rot_z(heading) * rot_x(outer) * rot_z(inner);
          // The body's rate: the table's about its axis plus the earth's, in body axes.
          const Eigen::Vector3d w_b = C_plate_b.transpose() * (actual * u_plate + C_n_plate.transpose() * w_ie_n);
          const double u = ia_b.dot(w_b);
          const double clean = bias + g.out(u);
          rec.samples.push_back(clean + drift + arw / std::sqrt(dt) * n01(rng));
          x_sum += actual + (C_n_plate * u_plate).dot(w_ie_n);
          y0_sum += clean;
          d_sum += drift;
          if (k % reading_every == 0) {
            const double reading = actual + readout_radps * n01(rng);
            rd_sum += reading, rd2_sum += reading * reading, ++readings;
          }
          turned += actual * dt;
          e_wander = wander_phi * e_wander + wander * std::abs(commanded) * wander_q * n01(rng);
          drift = gm_phi * drift + gm_q * n01(rng);
          t += dt;
        }
        t = rec.t1_s;
        rec.table_mean_radps = rd_sum / readings;
        const double var = (rd2_sum - rd_sum * rd_sum / readings) / (readings - 1);
        rec.table_sigma_radps = std::sqrt(std::max(var, 0.0) / readings);
        x_true.push_back(x_sum / per_record);
        y0.push_back(y0_sum / per_record);
        drift_mean.push_back(d_sum / per_record);
        told.push_back(std::move(rec));
      }
      // What the estimator is told: the table's measured rate and the geometry.
      const std::optional<double> earth =
          earth_rate_along_table_axis_radps(p.table_axis, p.outer_deg * kDeg, heading, lat);
      ASSERT_TRUE(earth);
      std::vector<RateRecord> recs, recs_white;
      for (size_t i = 0; i < rates_degps.size(); ++i) {
        const double commanded = rates_degps[i] * kDeg;
        const Told& tr = told[i];
        recs.push_back({tr.samples, commanded, tr.table_mean_radps, *earth, tr.table_sigma_radps, tr.t0_s, tr.t1_s});
        recs_white.push_back({tr.samples, commanded, tr.table_mean_radps, *earth});
      }
      Result<RateScaleFit> f = rate_test_axis(recs, figures, a), fw = rate_test_axis(recs_white);
      ASSERT_TRUE(f) << f.error().message;
      ASSERT_TRUE(fw) << fw.error().message;
      ASSERT_TRUE(f->earth_removed);
      ASSERT_EQ(f->drift_source, "given");
      // Truth: the projection of the noise-free response on [1, x, |x|].
      Eigen::MatrixXd X(x_true.size(), 3);
      Eigen::VectorXd Y(x_true.size());
      double drift_over_records = 0.0;
      for (size_t i = 0; i < x_true.size(); ++i) {
        X.row(static_cast<Eigen::Index>(i)) << 1.0, x_true[i], std::abs(x_true[i]);
        Y[static_cast<Eigen::Index>(i)] = y0[i];
        drift_over_records += drift_mean[i] / static_cast<double>(x_true.size());
      }
      const Eigen::Vector3d beta = X.colPivHouseholderQr().solve(Y);
      const Eigen::VectorXd res = Y - X * beta;
      Eigen::Index j = 0, j2 = 0;
      res.cwiseAbs().maxCoeff(&j);
      double second = 0.0;
      for (Eigen::Index i = 0; i < res.size(); ++i) {
        if (i != j && std::abs(res[i]) > second) second = std::abs(res[i]), j2 = i;
      }
      const double full = std::abs(beta[1]) * X.col(1).cwiseAbs().maxCoeff();
      // The worst rate stands out of the noise (the max is then linear in it).
      ASSERT_GT((std::abs(res[j]) - second) / full, 6.0 * f->sigma_nonlinearity) << j << " " << j2;
      const double truth[4] = {beta[1] - 1.0, 2.0 * beta[2] / beta[1], std::abs(res[j]) / full,
                               beta[0] + drift_over_records};
      for (const auto& [fit, out] : {std::pair{&*f, &tally}, std::pair{&*fw, &white_only}}) {
        const double est[4] = {fit->scale_factor, fit->asymmetry, fit->nonlinearity, fit->bias_radps};
        const double sig[4] = {fit->sigma_scale_factor, fit->sigma_asymmetry, fit->sigma_nonlinearity,
                               fit->sigma_bias_radps};
        for (int q = 0; q < 4; ++q) {
          ASSERT_TRUE(std::isfinite(sig[q]) && sig[q] > 0.0) << names[q];
          (*out)[a][q].add(est[q] - truth[q], sig[q]);
        }
      }
    }
  }
  for (int a = 0; a < 3; ++a) {
    std::printf("%s axis %c: the rate test's slope minus the scale factor along the input axis, rms %.3g ppm\n",
                grade.name, "xyz"[a], std::sqrt(ieee_gap2[a] / runs) * 1e6);
    for (int q = 0; q < 4; ++q) {
      const std::string what = std::string(grade.name) + " axis " + "xyz"[a] + " " + names[q];
      testutil::print_tally(what, tally[a][q], units[q], unit_names[q]);
      testutil::print_tally(what + " (white only)", white_only[a][q], units[q], unit_names[q]);
      testutil::expect_ratio_in_band(what, tally[a][q]);
    }
  }
}

// Tactical figures (the simulated lab's): 0.05 deg/sqrt(h), 1 deg/h bias,
// 0.5 deg/h turn-on, 0.05 deg/h Gauss-Markov at 750 s; 500 ppm scale factor
// errors, 150 ppm asymmetry, 1 mrad cross-axis.
TEST(RateTest, PerAxisSigmasMatchTheMonteCarloErrorsTactical) {
  monte_carlo({"tactical", 0.05, 1.0, 0.5, 0.05, 750.0, 500e-6, 150e-6, 1.0, 1e-3}, 14062026);
}

// MEMS figures: 0.3 deg/sqrt(h), 30 deg/h bias, 10 deg/h turn-on, 3 deg/h
// Gauss-Markov at 300 s (the drift between the records is about half the
// white noise of a record's mean); 2000 ppm scale factor, 500 ppm asymmetry,
// 2 mrad cross-axis, a nonlinearity five times the tactical unit's (about
// 700 ppm of full scale).
TEST(RateTest, PerAxisSigmasMatchTheMonteCarloErrorsMems) {
  monte_carlo({"mems", 0.3, 30.0, 10.0, 3.0, 300.0, 2000e-6, 500e-6, 5.0, 2e-3}, 14062027);
}

// The table's measured rate is used, not the commanded one: a table 200 ppm
// fast shows as 200 ppm of scale factor with the commanded rate only.
TEST(RateTest, TheTablesMeasuredRateSetsTheScaleFactor) {
  std::vector<RatePoint> with, without;
  for (double r : {10.0, -10.0, 50.0, -50.0, 100.0, -100.0}) {
    const double c = r * kDeg, actual = c * (1.0 + 2e-4), earth = -1.1e-5;
    const double y = 1e-5 + (actual + earth);  // a perfect gyro
    with.push_back({c, y, 1e-7, actual, earth});
    without.push_back({c, y, 1e-7, std::numeric_limits<double>::quiet_NaN(), earth});
  }
  Result<RateScaleFit> a = fit_rate_scale(with), b = fit_rate_scale(without);
  ASSERT_TRUE(a && b);
  EXPECT_NEAR(a->scale_factor, 0.0, 1e-9);
  EXPECT_NEAR(a->bias_radps, 1e-5, 1e-10);  // the earth's rate removed
  EXPECT_NEAR(b->scale_factor, 2e-4, 1e-9);
}

// The table's sigma enters through the slope, and the drift (given figures
// and the records' spans) only as the drift relative to its mean: for
// symmetric rates the slope's column is orthogonal to [1, |x|], so
// sigma(S)^2 = (s^2 + S^2 st^2) / sum x_i^2 exactly.
TEST(RateTest, TheTablesSigmaAndTheDriftEnterTheSigmas) {
  const double s = 1e-6, st = 2e-6;
  std::vector<RatePoint> pts;
  double sxx = 0.0;
  for (double r : {10.0, -10.0, 30.0, -30.0, 50.0, -50.0}) {
    const double x = r * kDeg;
    pts.push_back({x, 1e-5 + 1.001 * x + 1e-4 * std::abs(x), s, x, 0.0, st});
    sxx += x * x;
  }
  Result<RateScaleFit> f = fit_rate_scale(pts);
  ASSERT_TRUE(f);
  const double S = 1.0 + f->scale_factor;
  EXPECT_NEAR(f->sigma_scale_factor, std::sqrt((s * s + S * S * st * st) / sxx), 1e-12);
  EXPECT_EQ(f->drift_source, "none: no drift figures");
  // A common drift (the same in every mean) moves only the bias, which is
  // the bias averaged over the records: it is in no sigma.
  const Eigen::MatrixXd common = Eigen::MatrixXd::Constant(6, 6, 1e-12);
  Result<RateScaleFit> g = fit_rate_scale(pts, common);
  ASSERT_TRUE(g);
  EXPECT_GT(g->sigma_bias_radps, f->sigma_bias_radps);  // unprojected: the bias's sigma takes it
  EXPECT_NEAR(g->sigma_scale_factor, f->sigma_scale_factor, 1e-15);
  EXPECT_NEAR(g->sigma_asymmetry, f->sigma_asymmetry, 1e-12);
  EXPECT_FALSE(fit_rate_scale(pts, Eigen::MatrixXd::Identity(5, 5)));
  // rate_test_axis: a rate random walk between 20 s records 2 s apart.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<std::vector<double>> samples;
  std::vector<RateRecord> recs, no_spans;
  double t = 0.0;
  for (double r : {10.0, -10.0, 30.0, -30.0, 50.0, -50.0}) {
    std::vector<double>& y = samples.emplace_back();
    for (int k = 0; k < 2000; ++k) y.push_back(r * kDeg + 1e-4 * n01(rng));
    t += 2.0;
    recs.push_back({y, r * kDeg, r * kDeg, 0.0, std::numeric_limits<double>::quiet_NaN(), t, t + 20.0});
    no_spans.push_back({y, r * kDeg, r * kDeg, 0.0});
    t += 20.0;
  }
  RotationNoise rw;
  rw.rate_random_walk_radpsps.setConstant(1e-6);
  Result<RateScaleFit> with = rate_test_axis(recs, rw, 2), without = rate_test_axis(recs);
  Result<RateScaleFit> unknown_spans = rate_test_axis(no_spans, rw, 2);
  ASSERT_TRUE(with && without && unknown_spans);
  EXPECT_EQ(with->drift_source, "given");
  EXPECT_EQ(without->drift_source, "none: no drift figures");
  EXPECT_EQ(unknown_spans->drift_source, "none: the records' spans are not known");
  EXPECT_GT(with->sigma_asymmetry, without->sigma_asymmetry);
  EXPECT_GT(with->sigma_bias_radps, without->sigma_bias_radps);
  EXPECT_EQ(unknown_spans->sigma_asymmetry, without->sigma_asymmetry);
  EXPECT_FALSE(rate_test_axis(recs, rw, 3));
}

TEST(RateTest, WhatTheRatesCannotDetermineIsNaNWithAReason) {
  // One sign only: no asymmetry; three rates, two parameters: one dof for the nonlinearity.
  std::vector<RatePoint> one_sign{{0.1, 0.1001, 1e-6}, {0.2, 0.2002, 1e-6}, {0.4, 0.4003, 1e-6}};
  Result<RateScaleFit> f = fit_rate_scale(one_sign);
  ASSERT_TRUE(f);
  EXPECT_TRUE(std::isnan(f->asymmetry) && std::isnan(f->sigma_asymmetry));
  EXPECT_TRUE(std::isfinite(f->nonlinearity) && f->sigma_nonlinearity > 0.0);
  EXPECT_TRUE(std::isnan(f->sigma_bias_radps));  // the earth's rate is not given
  EXPECT_FALSE(f->earth_removed);
  EXPECT_NE(f->undetermined.find("asymmetry"), std::string::npos);
  EXPECT_NE(f->undetermined.find("earth"), std::string::npos);
  // +-10, +-50: asymmetry determined, nothing left for the nonlinearity.
  std::vector<RatePoint> four;
  for (double r : {10.0, -10.0, 50.0, -50.0}) four.push_back({r * kDeg, r * kDeg * 1.0002, 1e-6, r * kDeg, 0.0});
  f = fit_rate_scale(four);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->dof, 1);
  four.pop_back();
  f = fit_rate_scale(four);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->dof, 0);
  EXPECT_TRUE(std::isnan(f->nonlinearity) && std::isnan(f->sigma_nonlinearity));
  EXPECT_NE(f->undetermined.find("nonlinearity"), std::string::npos);
}

TEST(RateTest, LabelsNameTheAxisAndTheRate) {
  const std::optional<RateLabel> z = parse_rate_label("rate:-50");
  ASSERT_TRUE(z);
  EXPECT_EQ(z->body_axis, 2);
  EXPECT_EQ(z->rate_degps, -50.0);
  const std::optional<RateLabel> y = parse_rate_label("rate:-y:+30");
  ASSERT_TRUE(y);
  EXPECT_EQ(y->body_axis, 1);
  EXPECT_EQ(y->sign, -1.0);
  EXPECT_EQ(y->rate_degps, 30.0);
  EXPECT_FALSE(parse_rate_label("rate:w:10"));
  EXPECT_FALSE(parse_rate_label("rate:x:"));
  EXPECT_FALSE(parse_rate_label("rate:xy:10"));
}

TEST(RateTest, EarthRateAlongTheTableAxes) {
  const double lat = 48.0 * kDeg;
  // The inner axis at tilt 0 points down: -Omega sin L, whatever the heading.
  EXPECT_NEAR(*earth_rate_along_table_axis_radps(0, 0.0, std::nullopt, lat), -kOmegaEarth * std::sin(lat), 1e-12);
  // The tilt axis is horizontal: its heading is needed.
  EXPECT_FALSE(earth_rate_along_table_axis_radps(1, 0.0, std::nullopt, lat));
  EXPECT_NEAR(*earth_rate_along_table_axis_radps(1, 0.0, 60.0 * kDeg, lat), kOmegaEarth * std::cos(lat) * 0.5, 1e-12);
  // The inner axis tilted 90 deg about the base's x points along -y of the base (west at heading 0).
  EXPECT_NEAR(*earth_rate_along_table_axis_radps(0, 90.0 * kDeg, 90.0 * kDeg, lat), kOmegaEarth * std::cos(lat), 1e-12);
}

}  // namespace
}  // namespace ratebench::estimation
