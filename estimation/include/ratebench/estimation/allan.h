#pragma once
// Overlapping Allan deviation and the IEEE Std 952 noise terms.
//
// For a rate y sampled every tau0, with theta the cumulative sum of
// (y - mean) * tau0 (removing the mean changes no Allan variance and keeps
// theta small, so the second differences keep their precision), cluster size
// m and tau = m tau0:
//   avar(tau) = sum_k (theta[k+2m] - 2 theta[k+m] + theta[k])^2 / (2 tau^2 (M))
// over the M start points k used. Start points are every `stride` samples,
// stride = max(1, floor(m * stride_fraction)): 1 (fully overlapping) for
// stride_fraction = 0; the default 1/8 keeps 7/8 overlap, loses almost no
// statistical efficiency, and makes long records O(N) per octave.
// Cluster sizes are log-spaced, `per_octave` per factor of two, up to N/3.
//
// Confidence: the equivalent degrees of freedom for white FM noise (NIST SP
// 1065, Table 5, overlapping estimator) and a chi-square interval (Wilson-
// Hilferty quantiles) at 68.3 % (1 sigma).
//
// Noise terms from a weighted non-negative least-squares fit of
//   avar(tau) = N^2 / tau + (2 ln 2 / pi) B^2 + K^2 tau / 3
// in relative residuals. With the channel in `unit` (rad/s, m/s^2): N the
// angle (velocity) random walk in unit*sqrt(s), B the bias instability in
// unit, K the rate random walk in unit/sqrt(s).

#include <span>
#include <string>
#include <vector>

#include "ratebench/core/result.h"

namespace ratebench::estimation {

struct AllanOptions {
  int per_octave = 4;
  double stride_fraction = 0.125;
  size_t min_clusters = 3;  // avar(tau) needs at least this many 2 tau spans
  bool IsValid(std::string* why) const;
};

struct AllanCurve {
  std::vector<double> tau_s;
  std::vector<size_t> m;
  std::vector<double> adev;
  std::vector<double> adev_lo;  // 68.3 % interval
  std::vector<double> adev_hi;
  std::vector<double> edf;
};

struct NoiseTerms {
  double N = 0.0;  // white noise of the rate: unit * sqrt(s)  (e.g. rad/s * sqrt(s) = rad/sqrt(s))
  double B = 0.0;  // bias instability: unit
  double K = 0.0;  // rate random walk: unit / sqrt(s)
};

// Allan deviation of one channel sampled at a constant interval tau0_s.
Result<AllanCurve> allan_deviation(std::span<const double> rate, double tau0_s, const AllanOptions& options = {});

NoiseTerms fit_noise_terms(const AllanCurve& curve);

// The chi-square quantile of nu degrees of freedom at probability p
// (Wilson-Hilferty), exposed for tests.
double chi_square_quantile(double p, double nu);

}  // namespace ratebench::estimation
