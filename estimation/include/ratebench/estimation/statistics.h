#pragma once
// Means with honest uncertainties, and the distributions behind the reports.
// A sensor's noise is rarely white over a whole record (bias drift,
// Gauss-Markov states), so the sigma of a mean is taken from batch means: the
// record is cut into B equal batches and the spread of their means gives
// sigma_mean = std(batch means) / sqrt(B). The batches are sized from the
// data's own correlation: the integrated autocorrelation time tau_int =
// 1 + 2 sum_l rho(l) (samples; Sokal's window, the smallest W >= 5 tau_int(W),
// rho summed directly over the first lags, by FFT beyond), batch length 10 tau_int (rounded up), so that batch means
// are close to independent (for a Gauss-Markov process the batch-means variance is then low by about 5 %). For white
// noise this is std / sqrt(n); for correlated noise it does not pretend the samples are independent. A record shorter
// than 100 tau_int (fewer than 10 batches) leaves the sigma poorly determined: it is still given (from 2 batches at
// least), and flagged.
//
// Quantiles and tail probabilities are Boost.Math's (exact to double
// precision), not approximations.

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <span>
#include <vector>

#include "ratebench/core/samples.h"

namespace ratebench::estimation {

struct TriadMean {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_mean = Eigen::Vector3d::Zero();  // 1-sigma of the mean, per axis
  Eigen::Vector3d std = Eigen::Vector3d::Zero();         // sample standard deviation
  size_t n = 0;
  Eigen::Vector3d correlation_samples = Eigen::Vector3d::Ones();  // tau_int per axis, samples
  int batches_min = 0;                                            // fewest batches used on any axis
  bool sigma_reliable = true;  // false: the record is shorter than 100 tau_int on some axis
};

// Mean and its sigma of the gyro (gyro = true) or accelerometer triad of the
// samples. batches = 0: sized from the correlation time (above); batches >= 2:
// that many equal batches (fewer than 2 samples per batch falls back to
// std/sqrt(n)).
TriadMean triad_mean(std::span<const ImuSample> samples, bool gyro, int batches = 0);

// Integrated autocorrelation time of x in samples (>= 1 for positively
// correlated data; Sokal's automatic window, c = 5).
double integrated_correlation_samples(std::span<const double> x);

// Lagged products s_L = sum_{i=0}^{n-1-L} x_i x_{i+L} for L = 0 .. max_lag
// (clipped to n - 1), x as given (remove its mean first for an
// autocovariance). By FFT of the zero-padded series, O(n log n) (the plain
// double sum is O(n max_lag)); the rounding is about 1e-16 of s_0 at every lag.
std::vector<double> lagged_product_sums(std::span<const double> x, size_t max_lag);

// Mean of one series with its batch-means sigma (batches sized as above).
struct SeriesMean {
  double mean = 0.0, sigma_mean = 0.0, std = 0.0, correlation_samples = 1.0;
  int batches = 0;
  bool sigma_reliable = true;
};
SeriesMean series_mean(std::span<const double> x);

// Exact quantiles (Boost.Math): standard normal, chi-square with nu degrees
// of freedom, Student t with nu, F with (d1, d2); p in (0, 1).
double normal_quantile(double p);
double chi_square_quantile_exact(double p, double nu);
double student_t_quantile(double p, double nu);
double f_quantile(double p, double d1, double d2);

// P(X > x) for X chi-square with nu degrees of freedom (Boost.Math's gamma_q).
double chi_square_survival(double x, double nu);

// Regularised incomplete beta I_x(a, b) (Boost.Math's ibeta).
double incomplete_beta(double a, double b, double x);

// P(F > f) for F with (d1, d2) degrees of freedom.
double f_survival(double f, double d1, double d2);

// One-way analysis of variance over groups (trials) of observations (window
// means within each trial): the operating (within) versus shutdown (between)
// instability split of turn-on repeatability, with its F-test.
struct Anova {
  double between_ms = 0.0;  // mean square between groups
  double within_ms = 0.0;   // mean square within groups
  double df_between = 0.0, df_within = 0.0;
  double F = 0.0;
  double p_value = 1.0;  // P(F > observed) if the groups shared one mean
  // Variance components: sigma_between^2 = (MSB - MSW) / n0 (>= 0), sigma_within^2 = MSW.
  double sigma_between = 0.0, sigma_within = 0.0;
};
Anova one_way_anova(const std::vector<std::vector<double>>& groups);

// Two-sided confidence interval, at `confidence`, of the standard deviation
// of a normal population from the sample standard deviation s of n >= 2
// samples: s sqrt(nu / chi2_{(1+c)/2}(nu)) .. s sqrt(nu / chi2_{(1-c)/2}(nu)),
// nu = n - 1, exact quantiles (n = 2 at 95 %: 0.446 s .. 31.9 s). n < 2:
// lo = 0, hi = infinity (nothing is known).
struct Interval95 {  // the name is historical: the level is the caller's
  double lo = 0.0, hi = 0.0;
};
Interval95 std_interval(double s, size_t n, double confidence = 0.95);

// Least-squares line y = a + b x with the sigma of b (from the residuals).
struct LineFit {
  double intercept = 0.0, slope = 0.0, sigma_slope = 0.0;
};
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y);

// Weighted least-squares line y = a + b x, each y with its 1-sigma. The
// sigmas of a and b are the fit's covariance from the stated sigmas, scaled
// up by sqrt(chi2 / (n - 2)) when the scatter says the stated sigmas are too
// small (never scaled down). A sigma_y that is not positive and finite makes
// the fit unweighted, its sigmas then from the residuals alone: NaN
// (undetermined) for 2 points.
struct WeightedLineFit {
  double intercept = 0.0, slope = 0.0;
  double sigma_intercept = 0.0, sigma_slope = 0.0, covariance = 0.0;
  double chi2 = 0.0;  // sum of squared normalised residuals (weighted fits)
  size_t n = 0;
};
WeightedLineFit fit_line_weighted(std::span<const double> x, std::span<const double> y,
                                  std::span<const double> sigma_y);

// Sample mean and standard deviation (divisor n - 1): the one place these are
// written. std is NaN for fewer than 2 values; mean is NaN for none.
struct MeanStd {
  double mean = std::numeric_limits<double>::quiet_NaN();
  double std = std::numeric_limits<double>::quiet_NaN();
  size_t n = 0;
};
MeanStd mean_std(std::span<const double> x);

// The same, one value at a time (Welford's update: stable over millions of
// values, for data streamed in chunks), with the extremes.
struct RunningMeanStd {
  size_t n = 0;
  double mean = std::numeric_limits<double>::quiet_NaN();
  double min = std::numeric_limits<double>::infinity(), max = -std::numeric_limits<double>::infinity();
  void add(double x) {
    if (n++ == 0) mean = 0.0;
    const double d = x - mean;
    mean += d / static_cast<double>(n);
    m2_ += d * (x - mean);
    min = x < min ? x : min;
    max = x > max ? x : max;
  }
  double std() const {
    return n > 1 ? std::sqrt(m2_ / static_cast<double>(n - 1)) : std::numeric_limits<double>::quiet_NaN();
  }

 private:
  double m2_ = 0.0;
};

// The same for angles on a circle of `period` (360 for degrees): deviations
// are taken from the circular mean direction (atan2 of the summed sines and
// cosines), so values either side of the wrap average to the wrap, not to
// its opposite; the mean is returned in [0, period).
MeanStd circular_mean_std(std::span<const double> x, double period);

}  // namespace ratebench::estimation
