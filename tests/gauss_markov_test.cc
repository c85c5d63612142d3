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

}  // namespace
}  // namespace ratebench::estimation
