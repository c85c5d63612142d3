// Allan deviation: agreement with an independent direct computation, recovery
// of known noise terms, and confidence intervals that cover the truth as often
// as they claim.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ratebench/estimation/allan.h"

namespace ratebench::estimation {
namespace {

// Independent definition: averages of m consecutive samples, compared m apart,
// every start point, no cumulative sums.
double direct_avar(const std::vector<double>& y, size_t m) {
  const size_t n = y.size();
  std::vector<double> avg;
  for (size_t k = 0; k + m <= n; ++k) {
    double s = 0;
    for (size_t i = k; i < k + m; ++i) s += y[i];
    avg.push_back(s / static_cast<double>(m));
  }
  double sum = 0;
  size_t count = 0;
  for (size_t k = 0; k + m < avg.size(); ++k, ++count) sum += (avg[k + m] - avg[k]) * (avg[k + m] - avg[k]);
  return sum / (2.0 * static_cast<double>(count));
}

std::vector<double> white(size_t n, double sd, uint64_t seed, double offset = 0.0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, sd);
  std::vector<double> y(n);
  for (auto& v : y) v = offset + g(rng);
  return y;
}

TEST(Allan, FullyOverlappingMatchesDirectComputation) {
  std::vector<double> y = white(20000, 1e-4, 1, 7.3e-5);  // an offset must not matter
  // Add a random walk so more than one noise type is present.
  std::mt19937_64 rng(2);
  std::normal_distribution<double> g(0.0, 1e-6);
  double rw = 0;
  for (auto& v : y) v += (rw += g(rng));
  AllanOptions o;
  o.stride_fraction = 0.0;
  const auto c = allan_deviation(y, 0.01, o);
  ASSERT_TRUE(c);
  ASSERT_GE(c->tau_s.size(), 40u);
  for (size_t i = 0; i < c->m.size(); ++i) {
    if (c->m[i] > 2000) break;
    const double ref = std::sqrt(direct_avar(y, c->m[i]));
    EXPECT_NEAR(c->adev[i] / ref, 1.0, 1e-4) << "m = " << c->m[i];
    EXPECT_DOUBLE_EQ(c->tau_s[i], 0.01 * static_cast<double>(c->m[i]));
  }
}

TEST(Allan, ClusterSizesAreLogSpaced) {
  const auto c = allan_deviation(white(100000, 1.0, 3), 1.0, {});
  ASSERT_TRUE(c);
  for (size_t i = 1; i < c->m.size(); ++i) {
    EXPECT_GT(c->m[i], c->m[i - 1]);
    if (c->m[i] > 16) {
      EXPECT_LT(static_cast<double>(c->m[i]) / static_cast<double>(c->m[i - 1]), 1.25);
    }
  }
  EXPECT_LE(c->m.back(), 100000u / 3);
}

TEST(Allan, WhiteNoiseGivesMinusHalfSlopeAndItsDensity) {
  // Gyro with N = 0.05 deg/sqrt(h) at 200 Hz.
  const double N = 0.05 * M_PI / 180.0 / 60.0;
  const double fs = 200.0;
  const auto y = white(400000, N * std::sqrt(fs), 4);
  const auto c = allan_deviation(y, 1.0 / fs, {});
  ASSERT_TRUE(c);
  for (size_t i = 0; i < c->tau_s.size(); ++i) {
    if (c->tau_s[i] > 10) break;  // beyond, few clusters: see the coverage test
    EXPECT_NEAR(c->adev[i] * std::sqrt(c->tau_s[i]) / N, 1.0, 0.1) << c->tau_s[i];
  }
  const NoiseTerms t = fit_noise_terms(*c);
  EXPECT_NEAR(t.N / N, 1.0, 0.03);
  EXPECT_LT(t.K, 0.1 * N);
}

TEST(Allan, RateRandomWalkIsRecovered) {
  const double fs = 10.0, K = 1e-6, N = 1e-5;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> y(200000);
  double walk = 0;
  for (auto& v : y) {
    walk += K * std::sqrt(1.0 / fs) * g(rng);
    v = walk + N * std::sqrt(fs) * g(rng);
  }
  const auto c = allan_deviation(y, 1.0 / fs, {});
  ASSERT_TRUE(c);
  const NoiseTerms t = fit_noise_terms(*c);
  EXPECT_NEAR(t.N / N, 1.0, 0.05);
  EXPECT_NEAR(t.K / K, 1.0, 0.35);  // few long clusters: K is only known to tens of percent
}

TEST(Allan, ConfidenceIntervalsCoverTheTruthAsClaimed) {
  // 200 records of white noise; at each of several tau the 68.3 % interval
  // should hold the true ADEV in about 68 % of the records.
  const double sd = 1.0;
  int covered = 0, total = 0;
  for (int r = 0; r < 200; ++r) {
    const auto c = allan_deviation(white(4096, sd, 100 + static_cast<uint64_t>(r)), 1.0, {});
    ASSERT_TRUE(c);
    for (size_t i = 0; i < c->m.size(); ++i) {
      if (c->m[i] < 4 || c->m[i] > 256) continue;
      const double truth = sd / std::sqrt(static_cast<double>(c->m[i]));
      covered += (c->adev_lo[i] <= truth && truth <= c->adev_hi[i]);
      ++total;
    }
  }
  const double frac = static_cast<double>(covered) / total;
  EXPECT_GT(frac, 0.58);
  EXPECT_LT(frac, 0.78);
}

TEST(Allan, DefaultStrideAgreesWithFullOverlapStatistically) {
  const auto y = white(200000, 1.0, 9);
  AllanOptions full;
  full.stride_fraction = 0.0;
  const auto a = allan_deviation(y, 1.0, full);
  const auto b = allan_deviation(y, 1.0, {});
  ASSERT_TRUE(a && b);
  ASSERT_EQ(a->m, b->m);
  for (size_t i = 0; i < a->m.size(); ++i) {
    const double rel_ci = (a->adev_hi[i] - a->adev_lo[i]) / a->adev[i];
    EXPECT_LT(std::abs(b->adev[i] / a->adev[i] - 1.0), 0.25 * rel_ci + 1e-12) << a->m[i];
  }
}

TEST(Allan, RejectsTooShortRecords) {
  const auto c = allan_deviation(white(5, 1.0, 1), 1.0, {});
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("too short"), std::string::npos);
  EXPECT_FALSE(allan_deviation(white(100, 1.0, 1), 0.0, {}));
}

TEST(Allan, ChiSquareQuantilesAreAccurate) {
  // Tabulated values: chi2(0.975; 10) = 20.483, chi2(0.025; 10) = 3.247, chi2(0.5; 100) = 99.334.
  EXPECT_NEAR(chi_square_quantile(0.975, 10), 20.483, 0.05);
  EXPECT_NEAR(chi_square_quantile(0.025, 10), 3.247, 0.03);
  EXPECT_NEAR(chi_square_quantile(0.5, 100), 99.334, 0.01);
}

}  // namespace
}  // namespace ratebench::estimation
