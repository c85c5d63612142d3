#pragma once
// Monte Carlo checks of a reported sigma against the errors it describes,
// shared by the estimators' Monte Carlo tests.
//
// The held statistic is RMS error over RMS reported sigma. A calibrated
// estimator has E[e^2] = E[sigma^2] however the sigmas spread over the runs
// (each run draws its own unit, geometry and noise), so the ratio is 1 for a
// right sigma; RMS error over *mean* sigma exceeds 1 by sqrt(1 + CV^2) of
// that spread even then, so it is printed beside it, as is the RMS of each
// run's error over its own sigma (heavy-tailed when a sigma is estimated
// from few degrees of freedom).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace ratebench::testutil {

class SigmaTally {
 public:
  void add(double error, double sigma) {
    e2_ += error * error;
    s2_ += sigma * sigma;
    s_ += sigma;
    z2_ += error * error / (sigma * sigma);
    in1_ += std::abs(error) < sigma ? 1 : 0;
    in2_ += std::abs(error) < 2.0 * sigma ? 1 : 0;
    ++n_;
  }
  int n() const { return n_; }
  double rms_error() const { return std::sqrt(e2_ / n_); }
  double rms_sigma() const { return std::sqrt(s2_ / n_); }
  double mean_sigma() const { return s_ / n_; }
  double ratio() const { return rms_error() / rms_sigma(); }
  double ratio_to_mean_sigma() const { return rms_error() / mean_sigma(); }
  double rms_z() const { return std::sqrt(z2_ / n_); }
  double coverage1() const { return static_cast<double>(in1_) / n_; }
  double coverage2() const { return static_cast<double>(in2_) / n_; }

 private:
  double e2_ = 0.0, s2_ = 0.0, s_ = 0.0, z2_ = 0.0;
  int in1_ = 0, in2_ = 0, n_ = 0;
};

// One line: RMS error, RMS and mean sigma (in `unit`, a divisor named
// unit_name), the ratio to RMS sigma and to mean sigma, RMS z and the 1-
// and 2-sigma coverage.
inline void print_tally(const std::string& what, const SigmaTally& t, double unit = 1.0, const char* unit_name = "") {
  std::printf(
      "%-34s rms error %10.4g %-6s rms sigma %10.4g mean sigma %10.4g ratio %.3f (to mean sigma %.3f) rms z %.3f "
      "cover %3.0f%% %3.0f%%\n",
      what.c_str(), t.rms_error() / unit, unit_name, t.rms_sigma() / unit, t.mean_sigma() / unit, t.ratio(),
      t.ratio_to_mean_sigma(), t.rms_z(), 100.0 * t.coverage1(), 100.0 * t.coverage2());
}

// The band: RMS error / RMS sigma within [lo, hi] (0.8-1.25).
inline void expect_ratio_in_band(const std::string& what, const SigmaTally& t, double lo = 0.8, double hi = 1.25) {
  ASSERT_GT(t.n(), 0) << what;
  EXPECT_GT(t.ratio(), lo) << what;
  EXPECT_LT(t.ratio(), hi) << what;
}

// Coverage of the 1- and 2-sigma intervals within 3 binomial sigmas of
// 68.3 % and 95.4 % (for a Gaussian error with a right sigma).
inline void expect_gaussian_coverage(const std::string& what, const SigmaTally& t) {
  ASSERT_GT(t.n(), 0) << what;
  const double b1 = 3.0 * std::sqrt(0.683 * 0.317 / t.n()), b2 = 3.0 * std::sqrt(0.954 * 0.046 / t.n());
  EXPECT_NEAR(t.coverage1(), 0.683, b1) << what;
  EXPECT_GT(t.coverage2(), 0.954 - b2) << what;
}

// A Monte Carlo test's first seed, moved by RATEBENCH_MC_SEED when set, so
// the same test can be run by hand on other draws (the suite uses none).
inline uint64_t mc_seed(uint64_t suite_seed) {
  const char* v = std::getenv("RATEBENCH_MC_SEED");
  return v != nullptr && *v != '\0' ? suite_seed + std::strtoull(v, nullptr, 10) : suite_seed;
}

}  // namespace ratebench::testutil
