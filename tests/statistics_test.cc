// Statistics behind the reports: quantiles against published tables,
// batch-means sigma on correlated (Gauss-Markov) noise, incomplete beta and
// the F distribution against closed forms, one-way ANOVA's size under the
// null and its variance components, standard-deviation intervals (tables and
// Monte Carlo at several levels), line fits.

#include <gtest/gtest.h>

#include <algorithm>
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

TEST(Statistics, QuantilesMatchPublishedTables) {
  // Normal: z(0.975) = 1.959964, z(0.8413447) = 1.
  EXPECT_NEAR(normal_quantile(0.975), 1.959964, 1e-6);
  EXPECT_NEAR(normal_quantile(0.8413447460685429), 1.0, 1e-9);
  // Chi-square (e.g. NIST/SEMATECH e-Handbook Table 1.3.6.7.4).
  EXPECT_NEAR(chi_square_quantile_exact(0.025, 1), 0.000982, 5e-7);
  EXPECT_NEAR(chi_square_quantile_exact(0.975, 1), 5.024, 5e-4);
  EXPECT_NEAR(chi_square_quantile_exact(0.025, 2), 0.0506, 5e-5);
  EXPECT_NEAR(chi_square_quantile_exact(0.975, 2), 7.378, 5e-4);
  EXPECT_NEAR(chi_square_quantile_exact(0.025, 4), 0.484, 5e-4);
  EXPECT_NEAR(chi_square_quantile_exact(0.975, 4), 11.143, 5e-4);
  EXPECT_NEAR(chi_square_quantile_exact(0.025, 9), 2.700, 5e-4);
  EXPECT_NEAR(chi_square_quantile_exact(0.975, 9), 19.023, 5e-4);
  EXPECT_NEAR(chi_square_quantile_exact(0.05, 9), 3.325, 5e-4);
  EXPECT_NEAR(chi_square_quantile_exact(0.95, 9), 16.919, 5e-4);
  // Student t: t(0.975; 10) = 2.228, t(0.995; 3) = 5.841.
  EXPECT_NEAR(student_t_quantile(0.975, 10), 2.228, 5e-4);
  EXPECT_NEAR(student_t_quantile(0.995, 3), 5.841, 5e-4);
  // F: F(0.95; 5, 10) = 3.326, F(0.99; 2, 20) = 5.849.
  EXPECT_NEAR(f_quantile(0.95, 5, 10), 3.326, 5e-4);
  EXPECT_NEAR(f_quantile(0.99, 2, 20), 5.849, 5e-4);
  EXPECT_NEAR(f_survival(f_quantile(0.95, 5, 10), 5, 10), 0.05, 1e-12);
}

TEST(Statistics, StdIntervalMatchesChiSquareTables) {
  // sigma in [s sqrt(nu / chi2_{0.975}), s sqrt(nu / chi2_{0.025})], nu = n - 1,
  // from the table values above: n = 2: 0.446 .. 31.9; n = 3: 0.521 .. 6.29;
  // n = 5: 0.599 .. 2.87; n = 10: 0.688 .. 1.83.
  struct Row {
    size_t n;
    double lo, hi;
  };
  for (const Row& r :
       {Row{2, std::sqrt(1 / 5.024), std::sqrt(1 / 0.000982)}, Row{3, std::sqrt(2 / 7.378), std::sqrt(2 / 0.0506)},
        Row{5, std::sqrt(4 / 11.143), std::sqrt(4 / 0.484)}, Row{10, std::sqrt(9 / 19.023), std::sqrt(9 / 2.700)}}) {
    const Interval95 ci = std_interval(2.0, r.n, 0.95);
    EXPECT_NEAR(ci.lo / 2.0 / r.lo, 1.0, 1e-3) << r.n;  // the tables carry 4 digits
    EXPECT_NEAR(ci.hi / 2.0 / r.hi, 1.0, 1e-3) << r.n;
  }
  EXPECT_NEAR(std_interval(1.0, 2, 0.95).hi, 31.9, 0.05);  // the figure
  // The level is honoured: 90 % at n = 10 from chi2(0.05; 9), chi2(0.95; 9).
  const Interval95 ci90 = std_interval(1.0, 10, 0.90);
  EXPECT_NEAR(ci90.lo, std::sqrt(9 / 16.919), 1e-3);
  EXPECT_NEAR(ci90.hi, std::sqrt(9 / 3.325), 1e-3);
  EXPECT_TRUE(std::isinf(std_interval(1.0, 1, 0.95).hi));  // one sample: nothing known
}

TEST(Statistics, StdIntervalCoversAtEveryLevelAndFewSamples) {
  // Binomial bands: 4000 records give sd sqrt(p (1-p) / 4000) <= 0.8 %; 3.5 sd allowed.
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0.0, 1.0);
  const int records = 4000;
  for (size_t k : {2u, 3u, 5u}) {
    for (double level : {0.683, 0.9, 0.95}) {
      int covered = 0;
      for (int r = 0; r < records; ++r) {
        std::vector<double> x(k);
        double m = 0;
        for (auto& v : x) v = g(rng), m += v;
        m /= static_cast<double>(k);
        double ss = 0;
        for (double v : x) ss += (v - m) * (v - m);
        const Interval95 ci = std_interval(std::sqrt(ss / static_cast<double>(k - 1)), k, level);
        covered += ci.lo <= 1.0 && 1.0 <= ci.hi;
      }
      const double sd = std::sqrt(level * (1 - level) / records);
      EXPECT_NEAR(covered / static_cast<double>(records), level, 3.5 * sd) << "n " << k << " level " << level;
    }
  }
}

// An AR(1) (sampled Gauss-Markov) process of unit variance with correlation
// time tau samples, on top of white noise of sd w.
std::vector<double> gauss_markov(size_t n, double tau, double w, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const double phi = std::exp(-1.0 / tau), q = std::sqrt(1 - phi * phi);
  std::vector<double> x(n);
  double s = g(rng);
  for (auto& v : x) {
    s = phi * s + q * g(rng);
    v = s + w * g(rng);
  }
  return x;
}

TEST(Statistics, BatchMeansSigmaHoldsOnGaussMarkovNoise) {
  // tau = 20 samples: tau_int = (1 + phi) / (1 - phi) = 39 samples for the
  // Gauss-Markov part. 8000 samples hold 200 tau_int; the batches come out
  // about 400 samples long (20 of them).
  std::mt19937_64 rng(5);
  const int records = 600;
  int covered = 0, unreliable = 0;
  double sum_z2 = 0.0, sum_tau = 0.0;
  for (int r = 0; r < records; ++r) {
    const auto x = gauss_markov(8000, 20.0, 0.3, rng);
    const SeriesMean m = series_mean(x);
    unreliable += !m.sigma_reliable;
    const double z = m.mean / m.sigma_mean;  // the truth is 0
    covered += std::abs(z) <= 1.0;
    sum_z2 += z * z;
    sum_tau += m.correlation_samples;
  }
  const double phi = std::exp(-1.0 / 20.0);
  const double tau_true = (1.0 * (1 + phi) / (1 - phi) + 0.09) / 1.09;  // the white part dilutes it
  std::printf(
      "batch means on Gauss-Markov noise: |z| <= 1 in %.1f %% of %d records, rms z %.3f, tau_int %.1f (true %.1f), "
      "%d flagged\n",
      100.0 * covered / records, records, std::sqrt(sum_z2 / records), sum_tau / records, tau_true, unreliable);
  // A sigma from ~20 batches is t-distributed with ~19 dof: P(|t| <= 1) = 0.670;
  // binomial sd over 600 records 1.9 %, band 3.5 sd.
  EXPECT_NEAR(covered / static_cast<double>(records), 0.670, 0.067);
  EXPECT_NEAR(sum_tau / records / tau_true, 1.0, 0.15);
  EXPECT_LT(unreliable, records / 50);  // 200 tau_int is plenty: rarely flagged
  // The naive std / sqrt(n) would claim sqrt(39) = 6 times too small a sigma.
  const auto x = gauss_markov(8000, 20.0, 0.3, rng);
  const SeriesMean m = series_mean(x);
  EXPECT_GT(m.sigma_mean / (m.std / std::sqrt(8000.0)), 4.0);
}

TEST(Statistics, BatchMeansFlagsARecordTooShortForItsCorrelation) {
  std::mt19937_64 rng(6);
  const auto x = gauss_markov(2000, 200.0, 0.0, rng);  // 5 correlation times
  const SeriesMean m = series_mean(x);
  EXPECT_FALSE(m.sigma_reliable);
  EXPECT_LT(m.batches, 10);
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

namespace ratebench::estimation {
namespace {

TEST(Statistics, MeanAndStdAreTheSampleOnesAndUndeterminedBelowTwo) {
  const std::vector<double> x{1.0, 2.0, 4.0};
  const MeanStd m = mean_std(x);
  EXPECT_DOUBLE_EQ(m.mean, 7.0 / 3.0);
  EXPECT_NEAR(
      m.std,
      std::sqrt(((1 - 7.0 / 3) * (1 - 7.0 / 3) + (2 - 7.0 / 3) * (2 - 7.0 / 3) + (4 - 7.0 / 3) * (4 - 7.0 / 3)) / 2.0),
      1e-15);
  EXPECT_EQ(m.n, 3u);
  EXPECT_TRUE(std::isnan(mean_std(std::vector<double>{5.0}).std));
  EXPECT_TRUE(std::isnan(mean_std(std::vector<double>{}).mean));
}

TEST(Statistics, CircularMeanAveragesAcrossTheWrap) {
  // 359.8, 0.1, 0.3 deg: mean 0.0667 deg, std as on the line about it.
  const std::vector<double> a{359.8, 0.1, 0.3};
  const MeanStd m = circular_mean_std(a, 360.0);
  EXPECT_NEAR(m.mean, (-0.2 + 0.1 + 0.3) / 3.0, 1e-9);
  EXPECT_NEAR(m.std, mean_std(std::vector<double>{-0.2, 0.1, 0.3}).std, 1e-9);
  // An outlying first value does not decide the branch.
  const std::vector<double> b{181.0, 10.0, 11.0, 12.0, 9.0};
  const MeanStd mb = circular_mean_std(b, 360.0);
  EXPECT_NEAR(mb.std, mean_std(std::vector<double>{181.0, 10.0, 11.0, 12.0, 9.0}).std, 1e-9);
  const MeanStd neg = circular_mean_std(std::vector<double>{-0.5, -0.3}, 360.0);
  EXPECT_NEAR(neg.mean, 359.6, 1e-9);
}

TEST(Statistics, WeightedLineUsesTheStatedSigmasAndInflatesForScatter) {
  // Exact line, sigmas given: covariance from the sigmas alone (chi2 = 0).
  const std::vector<double> x{0, 1, 2, 3}, y{1, 3, 5, 7}, s{0.1, 0.1, 0.2, 0.2};
  const WeightedLineFit f = fit_line_weighted(x, y, s);
  EXPECT_NEAR(f.slope, 2.0, 1e-12);
  EXPECT_NEAR(f.intercept, 1.0, 1e-12);
  double sw = 0, swx = 0, swxx = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double w = 1 / (s[i] * s[i]);
    sw += w, swx += w * x[i], swxx += w * x[i] * x[i];
  }
  const double det = sw * swxx - swx * swx;
  EXPECT_NEAR(f.sigma_slope, std::sqrt(sw / det), 1e-12);
  EXPECT_NEAR(f.sigma_intercept, std::sqrt(swxx / det), 1e-12);
  EXPECT_NEAR(f.covariance, -swx / det, 1e-12);
  // Points ten times further off than their sigmas: the sigmas grow with sqrt(chi2 / dof).
  const std::vector<double> y2{1, 4, 4, 8};
  const WeightedLineFit g = fit_line_weighted(x, y2, s);
  EXPECT_NEAR(g.sigma_slope, std::sqrt(sw / det) * std::sqrt(g.chi2 / 2.0), 1e-12);
  EXPECT_GT(g.chi2, 2.0);
  // No sigmas and two points: nothing says how far off they are.
  const WeightedLineFit h = fit_line_weighted(std::vector<double>{0, 1}, std::vector<double>{0, 2}, {});
  EXPECT_NEAR(h.slope, 2.0, 1e-12);
  EXPECT_TRUE(std::isnan(h.sigma_slope));
}

}  // namespace
TEST(Statistics, RunningMeanStdMatchesTheBatchOneAndSaysUndeterminedBelowTwo) {
  std::vector<double> x;
  RunningMeanStd r;
  EXPECT_TRUE(std::isnan(r.mean));
  for (int i = 0; i < 100000; ++i) {
    x.push_back(1e6 + 1e-3 * std::sin(0.37 * i) + 1e-4 * (i % 7));  // a large offset: the naive sum loses it
    r.add(x.back());
    if (i == 0) {
      EXPECT_TRUE(std::isnan(r.std())) << "one value gives no spread";
    }
  }
  const MeanStd b = mean_std(x);
  EXPECT_EQ(r.n, b.n);
  // Each update rounds the mean to its ulp: a random walk of sqrt(n) ulps.
  const double ulp = std::nextafter(b.mean, 2e6) - b.mean;
  EXPECT_NEAR(r.mean, b.mean, 4.0 * ulp * std::sqrt(static_cast<double>(x.size())));
  EXPECT_NEAR(r.std(), b.std, 1e-9 * b.std + 1e-15);
  EXPECT_EQ(r.min, *std::min_element(x.begin(), x.end()));
  EXPECT_EQ(r.max, *std::max_element(x.begin(), x.end()));
}

}  // namespace ratebench::estimation
