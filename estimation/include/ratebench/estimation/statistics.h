#pragma once
// Means with honest uncertainties. A sensor's noise is rarely white over a
// whole record (bias drift, Gauss-Markov states), so the sigma of a mean is
// taken from batch means: the record is cut into B equal batches and the
// spread of their means gives sigma_mean = std(batch means) / sqrt(B). For
// white noise this equals std / sqrt(n); for correlated noise it does not
// pretend the samples are independent.

#include <Eigen/Core>
#include <span>
#include <vector>

#include "ratebench/core/samples.h"

namespace ratebench::estimation {

struct TriadMean {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_mean = Eigen::Vector3d::Zero();  // 1-sigma of the mean, per axis
  Eigen::Vector3d std = Eigen::Vector3d::Zero();         // sample standard deviation
  size_t n = 0;
};

// Mean and its sigma of the gyro (gyro = true) or accelerometer triad of the
// samples; `batches` >= 2 (fewer samples than batches falls back to std/sqrt(n)).
TriadMean triad_mean(std::span<const ImuSample> samples, bool gyro, int batches = 20);

// Regularised incomplete beta I_x(a, b) (continued fraction, Numerical
// Recipes' Lentz form), for the F and t distributions below.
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

// Two-sided confidence interval of a standard deviation s from n samples.
struct Interval95 {
  double lo = 0.0, hi = 0.0;
};
Interval95 std_interval(double s, size_t n, double confidence = 0.95);

// Least-squares line y = a + b x with the sigma of b (from the residuals).
struct LineFit {
  double intercept = 0.0, slope = 0.0, sigma_slope = 0.0;
};
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace ratebench::estimation
