// Gauss-Markov identification recovers a known time constant within the
// record-length limit sqrt(2 tau / T) of docs/estimation.md; a channel with
// nothing to identify is a result (identified = false, a reason), not an
// error; only unusable input is an error.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "ratebench/estimation/gauss_markov.h"

namespace ratebench::estimation {
namespace {

std::vector<double> gm_plus_white(double tau, double sigma, double white_sd, double fs, double T, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  const double dt = 1.0 / fs, phi = std::exp(-dt / tau);
  std::vector<double> y(static_cast<size_t>(T * fs));
  double m = sigma * g(rng);
  for (auto& v : y) {
    m = phi * m + sigma * std::sqrt(1 - phi * phi) * g(rng);
    v = 3e-5 + m + white_sd * g(rng);
  }
  return y;
}

TEST(GaussMarkov, RecoversTimeConstantNearTheRecordLengthLimit) {
  // White noise 20 times the GM sigma, as for a gyro whose noise hides the
  // drift; T = 200 tau, so the limit sqrt(2 tau / T) is 10 %.
  const double tau = 100.0, sigma = 1e-6, T = 20000.0, fs = 20.0;
  std::vector<double> rel;
  for (int r = 0; r < 20; ++r) {
    const auto y = gm_plus_white(tau, sigma, 20 * sigma, fs, T, 10 + static_cast<uint64_t>(r));
    const auto fit = fit_gauss_markov(y, fs, {});
    ASSERT_TRUE(fit) << fit.error().message;
    ASSERT_TRUE(fit->identified) << fit->reason;
    EXPECT_NEAR(fit->tau_sigma_limit_s / fit->tau_s, std::sqrt(2 * fit->tau_s / T), 1e-12);
    EXPECT_NEAR(fit->sigma / sigma, 1.0, 0.6) << r;
    rel.push_back(std::abs(fit->tau_s / tau - 1.0));
  }
  std::sort(rel.begin(), rel.end());
  const double limit = std::sqrt(2 * tau / T);
  EXPECT_LT(rel[rel.size() / 2], 2.0 * limit);      // median error within twice the limit
  EXPECT_LT(rel[rel.size() * 3 / 4], 4.0 * limit);  // three quarters within four times
}

TEST(GaussMarkov, DistinguishesTimeConstants) {
  for (double tau : {30.0, 300.0}) {
    const auto y = gm_plus_white(tau, 1e-6, 5e-6, 5.0, 400 * tau, 3);
    const auto fit = fit_gauss_markov(y, 5.0, {0.5 / tau * 5.0, 6, 40.0, 0.2});
    ASSERT_TRUE(fit) << fit.error().message;
    EXPECT_NEAR(fit->tau_s / tau, 1.0, 0.35) << tau;
  }
}

TEST(GaussMarkov, RejectsRecordsTooShort) {
  const auto y = gm_plus_white(100.0, 1e-6, 1e-6, 10.0, 300.0, 1);
  const auto fit = fit_gauss_markov(y, 10.0, {});
  ASSERT_FALSE(fit);
  EXPECT_EQ(fit.error().kind, ErrorKind::kBadInput);
  EXPECT_NE(fit.error().message.find("record"), std::string::npos);
}

TEST(GaussMarkov, AChannelWithoutDriftIsNotIdentifiedAndSaysWhy) {
  // White noise only: a usable record, nothing to identify. Not an error.
  std::mt19937_64 rng(21);
  std::normal_distribution<double> g(0.0, 1e-5);
  std::vector<double> y(40000);
  for (auto& v : y) v = g(rng);
  const auto fit = fit_gauss_markov(y, 20.0, {});
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_FALSE(fit->identified);
  EXPECT_FALSE(fit->reason.empty());
  EXPECT_TRUE(std::isnan(fit->tau_s));  // undetermined, not 0
  EXPECT_TRUE(std::isnan(fit->sigma));
  // A drift beside it, in the same record length, is identified.
  const auto drift = gm_plus_white(100.0, 1e-6, 5e-6, 20.0, 2000.0, 22);
  const auto ok = fit_gauss_markov(drift, 20.0, {});
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_TRUE(ok->identified) << ok->reason;
  EXPECT_GT(ok->tau_s, 0.0);
}

// The stated 1-sigma of tau and of sigma (the fit's sandwich covariance)
// covers the truth about 68 % of the time. 150 records of T = 200 tau; a
// calibrated 68.3 % covers with binomial sd 3.8 %: the band is 3 sd.
void coverage(double T_over_tau, int records, uint64_t seed0, double* frac_tau, double* frac_sigma,
              double* median_ratio, int* short_flags, int* identified = nullptr) {
  const double tau = 100.0, sigma = 1e-6, fs = 2.0;
  int ct = 0, cs = 0, used = 0;
  std::vector<double> ratio;
  *short_flags = 0;
  for (int r = 0; r < records; ++r) {
    const auto y = gm_plus_white(tau, sigma, 5 * sigma, fs, T_over_tau * tau, seed0 + static_cast<uint64_t>(r));
    const auto fit = fit_gauss_markov(y, fs, {});
    ASSERT_TRUE(fit) << fit.error().message;
    if (!fit->identified) continue;
    ++used;
    ASSERT_TRUE(std::isfinite(fit->tau_sigma_s) && fit->tau_sigma_s > 0.0);
    ASSERT_TRUE(std::isfinite(fit->sigma_sigma) && fit->sigma_sigma > 0.0);
    ct += std::abs(fit->tau_s - tau) < fit->tau_sigma_s;
    cs += std::abs(fit->sigma - sigma) < fit->sigma_sigma;
    ratio.push_back(fit->tau_s / tau);
    *short_flags += fit->tau_short_record;
  }
  ASSERT_GT(used, records / 2);
  if (identified) *identified = used;
  std::sort(ratio.begin(), ratio.end());
  *frac_tau = double(ct) / used;
  *frac_sigma = double(cs) / used;
  *median_ratio = ratio[ratio.size() / 2];
  std::printf(
      "T = %g tau, %d records (%d identified, seeds %llu..): 1-sigma of tau covered the truth in %.1f %%, of sigma in "
      "%.1f %%; median tau / truth %.3f; flagged short %d\n",
      T_over_tau, records, used, static_cast<unsigned long long>(seed0), 100 * *frac_tau, 100 * *frac_sigma,
      *median_ratio, *short_flags);
}

TEST(GaussMarkovMonteCarlo, OneSigmaOfTauAndSigmaCoversTheTruth) {
  double ft = 0, fsig = 0, med = 0;
  int flags = 0;
  coverage(200.0, 150, 7000, &ft, &fsig, &med, &flags);
  EXPECT_NEAR(med, 1.0, 0.05);
  const double p = 0.6826894921370859, sd = std::sqrt(p * (1 - p) / 150);
  EXPECT_NEAR(ft, p, 3 * sd);
  EXPECT_NEAR(fsig, p, 3 * sd);
  EXPECT_LE(flags, 3);  // a long record is rarely flagged (a fit with tau above T / 60)
}

TEST(GaussMarkovMonteCarlo, ShortRecordsAreFlagged) {
  // At 10 to 20 tau the fitted tau is short; nearly every such fit must say so.
  for (double r : {10.0, 15.0, 20.0}) {
    double ft = 0, fsig = 0, med = 0;
    int flags = 0, used = 0;
    coverage(r, 40, 9000, &ft, &fsig, &med, &flags, &used);
    EXPECT_LT(med, 0.9) << r;  // the shortening this flag is about (if it is ever fixed, flag less)
    EXPECT_GE(flags, used * 8 / 10) << r;
  }
}

}  // namespace
}  // namespace ratebench::estimation
