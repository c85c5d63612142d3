// The per-axis rate test against an independent simulator written here: its
// own earth rate and rotations, its own table (a rate error the table's
// encoder reports), and its own gyro model with scale factor, asymmetry and
// a nonlinearity (x^2 and x^3 terms: about 140 ppm of full scale at 30 deg/s,
// its worst rate clear of the next by about 15 sigma). Truth for what the least-squares fit
// estimates is the projection of this model's noise-free response on the
// fit's columns [1, x, |x|] over the rates, computed here by a QR solve.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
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

// One gyro axis: y = b + S w + a |w| + c2 w^2 + c3 w^3 (w rad/s).
struct GyroAxisTruth {
  double b, S, a, c2, c3;
  double out(double w) const { return b + S * w + a * std::abs(w) + c2 * w * w + c3 * w * w * w; }
};

struct Presented {
  int body_axis;   // 0 x, 1 y, 2 z
  int table_axis;  // 0 inner (about the plate's z), 1 outer (about the base's x)
  double inner_deg, outer_deg;
  double sign;  // body axis along the table's positive rate
};

TEST(RateTest, PerAxisSigmasMatchTheMonteCarloErrors) {
  std::mt19937_64 rng(testutil::mc_seed(14062026));
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double lat = 48.1 * kDeg;
  const Eigen::Vector3d w_ie_n(kOmegaEarth * std::cos(lat), 0.0, -kOmegaEarth * std::sin(lat));
  const std::vector<double> rates_degps{10, -10, 30, -30, 50, -50};
  const double rate_hz = 100.0, dwell_s = 10.0;
  const double arw = 0.05 * kDeg / 60.0;  // 0.05 deg/sqrt(h), rad/sqrt(s)
  const double table_rate_error = 2e-4;   // the table turns 200 ppm fast; its encoder says so
  // z by the inner axis (vertical); x by the tilt axis at inner 0; y by the tilt axis at inner -90 deg.
  const Presented axes[3] = {{0, 1, 0.0, 0.0, 1.0}, {1, 1, -90.0, 0.0, 1.0}, {2, 0, 0.0, 0.0, 1.0}};
  const int runs = 200;
  const char* names[4] = {"scale factor", "asymmetry", "nonlinearity", "bias"};
  testutil::SigmaTally tally[3][4];
  for (int run = 0; run < runs; ++run) {
    const double heading = 2.0 * kPi * u01(rng);
    for (const Presented& p : axes) {
      const GyroAxisTruth g{(1.0 + 2.0 * n01(rng)) * kDegph * 3.0, 1.0 + 500e-6 * n01(rng), 150e-6 * n01(rng),
                            (p.body_axis == 1 ? -250e-6 : 250e-6) / (50 * kDeg), 400e-6 / std::pow(50 * kDeg, 2)};
      std::vector<std::vector<double>> samples;
      std::vector<RatePoint> pts;
      std::vector<double> x_true, y_true;
      for (double r : rates_degps) {
        const double commanded = r * kDeg, actual = commanded * (1.0 + table_rate_error);
        const double dt = 1.0 / rate_hz;
        std::vector<double> ys;
        double w_axis_sum = 0.0;
        for (int k = 0; k < static_cast<int>(dwell_s * rate_hz); ++k) {
          const double t = (k + 0.5) * dt, turned = actual * t;
          const double inner = p.inner_deg * kDeg + (p.table_axis == 0 ? turned : 0.0);
          const double outer = p.outer_deg * kDeg + (p.table_axis == 1 ? turned : 0.0);
          const Eigen::Matrix3d C_n_b = rot_z(heading) * rot_x(outer) * rot_z(inner);
          // Body rate: the table's (about the plate's z, or the base's x seen in the plate) plus the earth's.
          const Eigen::Vector3d w_table_b =
              p.table_axis == 0 ? Eigen::Vector3d(0, 0, actual)
                                : Eigen::Vector3d(rot_z(inner).transpose() * Eigen::Vector3d(actual, 0, 0));
          const Eigen::Vector3d w_b = w_table_b + C_n_b.transpose() * w_ie_n;
          const double w = w_b[p.body_axis];
          w_axis_sum += w;
          ys.push_back(g.out(w) + arw / std::sqrt(dt) * n01(rng));
        }
        x_true.push_back(w_axis_sum / static_cast<double>(ys.size()));
        y_true.push_back(g.out(x_true.back()));
        samples.push_back(std::move(ys));
      }
      // What the estimator is told: the table's measured rate and the geometry.
      const std::optional<double> earth =
          earth_rate_along_table_axis_radps(p.table_axis, p.outer_deg * kDeg, heading, lat);
      ASSERT_TRUE(earth);
      std::vector<RateRecord> recs;
      for (size_t i = 0; i < rates_degps.size(); ++i) {
        const double commanded = rates_degps[i] * kDeg;
        recs.push_back({samples[i], p.sign * commanded, p.sign * commanded * (1.0 + table_rate_error), *earth});
      }
      Result<RateScaleFit> f = rate_test_axis(recs);
      ASSERT_TRUE(f) << f.error().message;
      ASSERT_TRUE(f->earth_removed);
      // Truth: the projection of the noise-free response on [1, x, |x|].
      Eigen::MatrixXd X(x_true.size(), 3);
      Eigen::VectorXd Y(x_true.size());
      for (size_t i = 0; i < x_true.size(); ++i) {
        X.row(i) << 1.0, x_true[i], std::abs(x_true[i]);
        Y[i] = y_true[i];
      }
      const Eigen::Vector3d beta = X.colPivHouseholderQr().solve(Y);
      const Eigen::VectorXd res = Y - X * beta;
      Eigen::Index j = 0, j2 = 0;
      res.cwiseAbs().maxCoeff(&j);
      double second = 0.0;
      for (Eigen::Index i = 0; i < res.size(); ++i) {
        if (i != j && std::abs(res[i]) > second) second = std::abs(res[i]), j2 = i;
      }
      const double fs = std::abs(beta[1]) * X.col(1).cwiseAbs().maxCoeff();
      // The worst rate stands out of the noise (the max is then linear in it).
      ASSERT_GT((std::abs(res[j]) - second) / fs, 6.0 * f->sigma_nonlinearity) << j << " " << j2;
      const double truth[4] = {beta[1] - 1.0, 2.0 * beta[2] / beta[1], std::abs(res[j]) / fs, beta[0]};
      const double est[4] = {f->scale_factor, f->asymmetry, f->nonlinearity, f->bias_radps};
      const double sig[4] = {f->sigma_scale_factor, f->sigma_asymmetry, f->sigma_nonlinearity, f->sigma_bias_radps};
      for (int q = 0; q < 4; ++q) {
        ASSERT_TRUE(std::isfinite(sig[q]) && sig[q] > 0.0) << names[q];
        tally[p.body_axis][q].add(est[q] - truth[q], sig[q]);
      }
    }
  }
  for (int a = 0; a < 3; ++a) {
    for (int q = 0; q < 4; ++q) {
      const std::string what = std::string("axis ") + "xyz"[a] + " " + names[q];
      testutil::print_tally(what, tally[a][q]);
      testutil::expect_ratio_in_band(what, tally[a][q]);
    }
  }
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
