// Statistics behind the reports: batch-means sigma, incomplete beta and the
// F distribution against closed forms, one-way ANOVA's size under the null
// and its variance components, standard-deviation intervals, line fits.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {
namespace {

TEST(Statistics, IncompleteBetaAndFAgreeWithClosedForms) {
  EXPECT_NEAR(incomplete_beta(2, 3, 0.5), 0.6875, 1e-12);
  EXPECT_NEAR(incomplete_beta(1, 1, 0.3), 0.3, 1e-12);
  // For d1 = 2: P(F > f) = (1 + 2 f / d2)^(-d2 / 2).
  for (double f : {0.1, 1.0, 3.0, 10.0}) {
    EXPECT_NEAR(f_survival(f, 2, 10), std::pow(1 + 2 * f / 10, -5.0), 1e-10) << f;
  }
  EXPECT_NEAR(f_survival(1.0, 7, 7), 0.5, 1e-10);  // symmetric about 1 for equal dfs
}

TEST(Statistics, AnovaHasItsNominalSizeAndRecoversVarianceComponents) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  int rejects = 0;
  const int sims = 400;
  for (int s = 0; s < sims; ++s) {
    std::vector<std::vector<double>> g(8, std::vector<double>(20));
    for (auto& grp : g) {
      for (auto& v : grp) v = n(rng);
    }
    rejects += one_way_anova(g).p_value < 0.05;
  }
  EXPECT_NEAR(static_cast<double>(rejects) / sims, 0.05, 0.03);
  // Between-trial sigma 2, within 0.5, many trials.
  std::vector<std::vector<double>> g(200, std::vector<double>(30));
  for (auto& grp : g) {
    const double m = 2.0 * n(rng);
    for (auto& v : grp) v = m + 0.5 * n(rng);
  }
  const Anova a = one_way_anova(g);
  EXPECT_NEAR(a.sigma_between, 2.0, 0.3);  // 3 x its 5 % sampling sigma for 200 groups
  EXPECT_NEAR(a.sigma_within, 0.5, 0.02);
  EXPECT_LT(a.p_value, 1e-10);
}

TEST(Statistics, StdIntervalCoversAsClaimed) {
  std::mt19937_64 rng(2);
  std::normal_distribution<double> n(0.0, 1.0);
  int covered = 0;
  for (int s = 0; s < 1000; ++s) {
    double m = 0, m2 = 0;
    const int k = 10;
    std::vector<double> x(k);
    for (auto& v : x) v = n(rng), m += v;
    m /= k;
    for (double v : x) m2 += (v - m) * (v - m);
    const Interval95 ci = std_interval(std::sqrt(m2 / (k - 1)), k);
    covered += ci.lo <= 1.0 && 1.0 <= ci.hi;
  }
  EXPECT_NEAR(covered / 1000.0, 0.95, 0.025);
}

TEST(Statistics, LineFitRecoversSlopeWithItsSigma) {
  std::vector<double> x, y;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 0.1);
  for (int i = 0; i < 100; ++i) {
    x.push_back(i);
    y.push_back(1.0 + 0.02 * i + n(rng));
  }
  const LineFit f = fit_line(x, y);
  EXPECT_NEAR(f.slope, 0.02, 4 * f.sigma_slope);
  EXPECT_NEAR(f.sigma_slope, 0.1 / std::sqrt(100 * 833.25), 0.3 * f.sigma_slope);
}

}  // namespace
}  // namespace ratebench::estimation
