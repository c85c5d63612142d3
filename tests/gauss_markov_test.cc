// Gauss-Markov identification recovers a known time constant within the
// record-length limit sqrt(2 tau / T) of docs/estimation.md; a channel with
// nothing to identify is a result (identified = false, a reason), not an
// error; only unusable input is an error.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "ratebench/estimation/gauss_markov.h"
#include "ratebench/estimation/statistics.h"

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

// White noise alone must not be taken for drift. Before the significance
// test a white channel was "identified" whenever its autocorrelation at one
// stopband period came out positive (about half the time), with a tau under
// that period fitted to a noise bump. The white noise here is drawn by the
// test itself (no ratebench code), 5e-5 per sample at 20 Hz, at 40k and
// 400k samples; the rule's false alarm is 1 %.
// P(X <= k) for X ~ Binomial(n, p).
double binomial_cdf(int k, int n, double p) {
  double cdf = 0.0;
  for (int i = 0; i <= k; ++i) {
    cdf += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) + i * std::log(p) +
                    (n - i) * std::log1p(-p));
  }
  return cdf;
}
// Smallest k with P(X > k) <= tail.
int binomial_upper(int n, double p, double tail) {
  int k = 0;
  while (k < n && 1.0 - binomial_cdf(k, n, p) > tail) ++k;
  return k;
}
// Largest k with P(X < k) <= tail.
int binomial_lower(int n, double p, double tail) {
  int k = 0;
  while (k < n && binomial_cdf(k, n, p) <= tail) ++k;
  return k;
}

// White noise alone at one record length.
void white_noise_false_alarms(size_t samples, int records, uint64_t seed0) {
  const GaussMarkovOptions o;
  int identified = 0, above_10 = 0;
  double sz = 0.0, szz = 0.0;
  for (int r = 0; r < records; ++r) {
    std::mt19937_64 rng(seed0 + static_cast<uint64_t>(r));
    std::normal_distribution<double> g(0.0, 5e-5);
    std::vector<double> y(samples);
    for (auto& v : y) v = g(rng);
    const auto fit = fit_gauss_markov(y, 20.0, o);
    EXPECT_TRUE(fit) << fit.error().message;
    if (!fit) continue;
    EXPECT_TRUE(std::isfinite(fit->correlation_z));
    sz += fit->correlation_z;
    szz += fit->correlation_z * fit->correlation_z;
    above_10 += fit->correlation_z > normal_quantile(0.9);
    if (fit->identified) {
      ++identified;
    } else {
      EXPECT_FALSE(fit->reason.empty());
      EXPECT_TRUE(std::isnan(fit->tau_s) && std::isnan(fit->sigma));
    }
  }
  const double mean = sz / records, sd = std::sqrt(szz / records - mean * mean);
  std::printf(
      "white noise, %zu samples at 20 Hz, %d records (seeds %llu..): identified %d (false alarm %.0f %%), z mean %.3f "
      "sd %.3f, z above the 10 %% quantile %d\n",
      samples, records, static_cast<unsigned long long>(seed0), identified, 100 * o.false_alarm, mean, sd, above_10);
  // The rate: at most the binomial count that a 1 % false alarm exceeds with probability 0.1 %.
  EXPECT_LE(identified, binomial_upper(records, o.false_alarm, 1e-3));
  // The statistic's white-noise scatter is the stated one (what sets the rate): sd 1 within 3 sd of a
  // sample sd, mean 0 within 3 sd, the 10 % tail within its binomial band.
  EXPECT_NEAR(sd, 1.0, 3.0 / std::sqrt(2.0 * records));
  EXPECT_NEAR(mean, 0.0, 3.0 / std::sqrt(records));
  EXPECT_LE(above_10, binomial_upper(records, 0.1, 1e-3));
  EXPECT_GE(above_10, binomial_lower(records, 0.1, 1e-3));
}

TEST(GaussMarkovFalseAlarm, WhiteNoiseOf40kSamplesIsIdentifiedAtMostAtTheFalseAlarmRate) {
  white_noise_false_alarms(40000, 100, 31000);
}

TEST(GaussMarkovFalseAlarm, WhiteNoiseOf400kSamplesIsIdentifiedAtMostAtTheFalseAlarmRate) {
  white_noise_false_alarms(400000, 100, 32000);
}

// Drift the method is meant for is still found: an AR(1) Gauss-Markov
// process (gm_plus_white above: x_{k+1} = exp(-dt/tau) x_k + sigma
// sqrt(1 - exp(-2 dt/tau)) w_k) plus white noise, at 50 tau.
TEST(GaussMarkovFalseAlarm, RealDriftIsStillIdentifiedAtFiftyTau) {
  struct Case {
    double fs, white_over_sigma;
  };
  const double tau = 100.0, sigma = 1e-6;
  for (const Case c : {Case{2.0, 5.0}, Case{20.0, 20.0}}) {
    const int records = 100;
    int identified = 0;
    std::vector<double> tau_ratio, sigma_ratio;
    for (int r = 0; r < records; ++r) {
      const auto y = gm_plus_white(tau, sigma, c.white_over_sigma * sigma, c.fs, 50 * tau, 41000 + r);
      const auto fit = fit_gauss_markov(y, c.fs, {});
      ASSERT_TRUE(fit) << fit.error().message;
      if (!fit->identified) continue;
      ++identified;
      tau_ratio.push_back(fit->tau_s / tau);
      sigma_ratio.push_back(fit->sigma / sigma);
    }
    std::sort(tau_ratio.begin(), tau_ratio.end());
    std::sort(sigma_ratio.begin(), sigma_ratio.end());
    std::printf(
        "drift tau %g s, white %g x sigma at %g Hz, T = 50 tau: identified %d of %d, median tau %.3f, sigma "
        "%.3f of the truth\n",
        tau, c.white_over_sigma, c.fs, identified, records, tau_ratio[tau_ratio.size() / 2],
        sigma_ratio[sigma_ratio.size() / 2]);
    EXPECT_GE(identified, 95) << c.fs;
    // 0.89 at 50 tau (the known shortening); the median of 100 fits scatters by about 0.045 (sd of log tau
    // about 0.35 per fit): 3 sd.
    EXPECT_NEAR(tau_ratio[tau_ratio.size() / 2], 0.89, 0.13) << c.fs;
    EXPECT_NEAR(sigma_ratio[sigma_ratio.size() / 2], 1.0, 0.1) << c.fs;
  }
}

// A drift faster than one stopband period is refused with a reason that says
// how to resolve it; with the stopband raised it is identified.
TEST(GaussMarkovFalseAlarm, ATauBelowTheStopbandPeriodIsRefusedUntilTheStopbandIsRaised) {
  const double tau = 8.0, sigma = 1e-6, fs = 20.0;
  const auto y = gm_plus_white(tau, sigma, 2 * sigma, fs, 100 * tau, 51);
  const auto slow = fit_gauss_markov(y, fs, {});  // 0.05 Hz: a 20 s period
  ASSERT_TRUE(slow) << slow.error().message;
  EXPECT_FALSE(slow->identified);
  EXPECT_NE(slow->reason.find("stopband"), std::string::npos) << slow->reason;
  GaussMarkovOptions o;
  o.lowpass_stopband_hz = 0.5;  // a 2 s period
  const auto fast = fit_gauss_markov(y, fs, o);
  ASSERT_TRUE(fast) << fast.error().message;
  ASSERT_TRUE(fast->identified) << fast->reason;
  EXPECT_NEAR(fast->tau_s / tau, 1.0, 3 * fast->tau_sigma_s / tau + 0.1);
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
