#pragma once
// Allan, modified Allan and total deviation (NIST SP 1065), exactly, at
// every reported tau; per-tau noise identification and calibrated
// confidence intervals; the IEEE Std 952 noise terms.
//
// Estimators. For a rate y_i sampled every tau0 (n samples), the phase (the
// integrated rate) is x_0 = 0, x_{i+1} = x_i + (y_i - mean(y)) tau0, N = n + 1
// points (removing the mean adds a linear phase trend, which every one of
// these second-difference estimators cancels, and keeps x small so the
// differences keep their precision). With cluster size m, tau = m tau0 and
// d_k = x_{k+2m} - 2 x_{k+m} + x_k:
//   adev (fully overlapping): avar = sum_{k=0}^{N-2m-1} d_k^2 / (2 tau^2 (N-2m))
//   mdev: mvar = sum_{j=0}^{N-3m} (sum_{i=j}^{j+m-1} d_i)^2 / (2 m^2 tau^2 (N-3m+1))
//   tdev (TOTAL deviation, SP 1065 eq. 25, not the time deviation):
//         totvar = sum_{i=1}^{N-2} (x*_{i-m} - 2 x_i + x*_{i+m})^2 / (2 tau^2 (N-2)),
//         x* the phase reflected about both ends (x*_{-j} = 2 x_0 - x_j,
//         x*_{N-1+j} = 2 x_{N-1} - x_{N-1-j}).
// Every start point is used: no stride, no decimation. Each tau costs O(N)
// (three loads and two multiply-adds per term); cluster sizes up to a few
// thousand run block by block over x so that a block is read from cache once
// for all of them, and the start points are split between `threads` threads
// (each sums its own range; the partial sums are added in a fixed order, so
// a result depends on the thread count only in the last bits).
// Cluster sizes are log-spaced, `per_octave` per factor of two (floor of
// 2^(k/per_octave), duplicates dropped), m <= n / min_clusters; or exactly
// the list given in `cluster_sizes`.
//
// Confidence. At each tau the dominant power-law noise (S_y(f) ~ f^alpha:
// 2 white PM, 1 flicker PM, 0 white FM, -1 flicker FM, -2 random-walk FM) is
// identified by the lag-1 autocorrelation method (Riley and Greenhall 2004)
// on the non-overlapping m-averages of y, linearly detrended, differenced
// until rho = r1 / (1 + r1) < 0.25 (at most twice); alpha = -round(2 rho) -
// 2 d. That needs 30 averages or more; at longer tau the median alpha of the
// last octave that could be identified is carried on (a limit: a noise type
// that only appears beyond N/30 samples is not seen).
// Equivalent degrees of freedom: each estimator is a mean of M squares of a
// stationary Gaussian sequence s_k = sum_i g_i w_{k+i} (w white; g the
// estimator's filter applied to the noise's generating white sequence:
// differenced once for white PM, as is for white FM, summed once for
// random-walk FM). Then var(avar^) = 2/M^2 sum_{j,k} C(j-k)^2 exactly, and
// edf = 2 E^2 / var = M / sum_{|l|<M} (1 - |l|/M) rho(l)^2 with rho = C/C(0)
// (this is the quantity Greenhall's algorithm evaluates). rho has support
// |l| < filter length; for m > 128 it is evaluated at m' = 128 with M scaled
// by m'/m (the continuous limit; the error is O(1/m')). Flicker types take
// the geometric mean of the two neighbouring integer types' edf. The total
// deviation uses SP 1065's edf = b (T/tau) - c (white FM 1.50, 0; flicker FM
// 1.17, 0.22; random-walk FM 0.93, 0.36; PM types as white FM). Interval:
// var * edf / chi2_{(1+c)/2}(edf) .. var * edf / chi2_{(1-c)/2}(edf), exact
// chi-square quantiles (Boost.Math), c = `confidence` (68.27 % = 1 sigma).
// Tested by Monte Carlo (tests/allan_test.cc) for white and random-walk FM.
//
// Noise terms (IEEE Std 952): a generalised least-squares fit of
//   avar(tau) = 3 Q^2 / tau^2 + N^2 / tau + (2 ln 2 / pi) B^2
//               + K^2 tau / 3 (1 + 1 / (2 m^2)) + R^2 tau^2 / 2
// (the K term exact for a sampled random walk of the rate) to the Allan
// variance at every tau of the curve, linear in (Q^2, N^2, B^2, K^2, R^2)
// and unconstrained (so unbiased: a term is never forced to 0). The weights
// are the full covariance of the Allan variance estimates, neighbouring taus
// included (they share the data and are strongly correlated): for a Gaussian
// process, cov(avar^_a, avar^_b) = sum_{j,k} 2 Gamma_ab(k - j)^2 /
// (4 tau_a^2 tau_b^2 M_a M_b), Gamma_ab the cross-covariance of the second
// differences of the phase at cluster sizes a and b, from the generalised
// covariance of each noise (white PM Q^2 [t = 0]; white FM -N^2 |t| / 2;
// flicker FM B^2 t^2 ln|t| / (2 pi); random-walk FM K^2 |t|^3 / 12) under the
// fitted model; iterated four times from weights edf / (2 avar^2). The
// covariance of the terms is then (A' S^-1 A)^-1, scaled up by the reduced
// chi-square where the model does not fit the curve (e.g. a Gauss-Markov
// drift's bump). A term whose squared coefficient is below 2 sigma of itself
// (or negative) is not resolved: reported as an upper bound (the coefficient,
// at least 0, plus 2 sigma: about 97.7 % one-sided), never as a number.
// Sigma of a resolved term by the delta method: sigma(c) / (2 c) relative.
// Tested by Monte Carlo (tests/noise_terms_test.cc).
// B is also read, as IEEE 952 does by hand, from the minimum of the adev
// curve: B_flat = min adev / sqrt(2 ln 2 / pi) (0.664), with the interval of
// the curve at that tau. The minimum is a floor (resolved) when a later
// well-known tau's interval lies wholly above it (the curve turns up), or,
// flat to the end, when the fit resolves the flicker term B; otherwise (white
// noise still falling, whose lowest scattered point is no floor) it is only
// an upper bound. Taking the lowest of many points biases it down by a
// fraction of that tau's interval.
// With the channel in `unit` (rad/s, m/s^2): Q in unit*s (angle, velocity),
// N the angle (velocity) random walk in unit*sqrt(s), B the bias instability
// in unit, K the rate random walk in unit/sqrt(s), R the rate ramp in unit/s.

#include <span>
#include <string>
#include <vector>

#include "ratebench/core/result.h"

namespace ratebench::estimation {

enum class AllanKind { adev, mdev, tdev };

// "adev", "mdev", "tdev" (total deviation); false if unknown.
bool parse_allan_kind(const std::string& name, AllanKind* kind);
const char* allan_kind_name(AllanKind kind);

struct AllanOptions {
  int per_octave = 4;
  AllanKind kind = AllanKind::adev;
  size_t min_clusters = 3;                 // m <= n / min_clusters
  std::vector<size_t> cluster_sizes;       // if not empty: exactly these m (each in 1 .. n / min_clusters)
  double confidence = 0.6826894921370859;  // two-sided, of the interval (1 sigma)
  int threads = 0;                         // 0: up to 2 (the hardware's count), for long records only
  bool IsValid(std::string* why) const;
};

struct AllanCurve {
  AllanKind kind = AllanKind::adev;
  std::vector<double> tau_s;
  std::vector<size_t> m;
  std::vector<double> adev;     // the deviation of `kind` (named adev for the callers' sake)
  std::vector<double> adev_lo;  // `confidence` interval
  std::vector<double> adev_hi;
  std::vector<double> edf;
  std::vector<int> alpha;              // noise type used for the edf (2 .. -2, see above)
  std::vector<bool> alpha_identified;  // false: carried on from shorter tau
  std::vector<size_t> terms;           // number of squares summed
};

// One IEEE 952 term: a number with its 1-sigma, or an upper bound.
struct NoiseTermEstimate {
  bool resolved = false;
  double value = 0.0;         // resolved: the estimate; else the fit's value, 0 if it came out negative
  double sigma = 0.0;         // resolved only: 1-sigma of value (NaN otherwise)
  double upper_bound = 0.0;   // not resolved only (NaN otherwise)
  double lo = 0.0, hi = 0.0;  // resolved: 68 % interval (B_flat: the curve's interval at its minimum)
};

struct NoiseTerms {
  // N, B, K as plain numbers: the fitted estimate where resolved, else its
  // upper bound (the `noise` key of analyze allan's JSON).
  double N = 0.0;  // white noise of the rate: unit * sqrt(s)  (e.g. rad/s * sqrt(s) = rad/sqrt(s))
  double B = 0.0;  // bias instability: unit
  double K = 0.0;  // rate random walk: unit / sqrt(s)
  // The same with their uncertainty, and the others.
  NoiseTermEstimate Q_term;   // quantisation: unit * s
  NoiseTermEstimate N_term;   // unit * sqrt(s)
  NoiseTermEstimate B_term;   // fitted bias instability: unit
  NoiseTermEstimate K_term;   // unit / sqrt(s)
  NoiseTermEstimate R_term;   // rate ramp: unit / s
  NoiseTermEstimate B_flat;   // min adev / 0.664: unit
  double B_flat_tau_s = 0.0;  // where the minimum is
  double chi2_per_dof = 0.0;  // of the fit (about 1 when the model describes the curve)
  double sigma_scale = 1.0;   // the factor applied to the sigmas (sqrt of chi2_per_dof when above 1)
  size_t taus_used = 0;
};

// The deviation of one channel sampled at a constant interval tau0_s.
Result<AllanCurve> allan_deviation(std::span<const double> rate, double tau0_s, const AllanOptions& options = {});

// Fit to an adev curve (the Allan variance model; not meaningful for mdev or
// tdev curves). Needs the curve's m, terms and edf (as allan_deviation fills them).
NoiseTerms fit_noise_terms(const AllanCurve& curve);

// Equivalent degrees of freedom of the overlapping (kind adev) or modified
// (mdev) estimator at cluster size m over N phase points for noise type
// alpha; exposed for tests.
double allan_edf(AllanKind kind, int alpha, size_t m, size_t N);
// The same by Greenhall and Riley's algorithm (the one used for the flicker
// types, alpha = 1 and -1); exposed for tests.
double allan_edf_greenhall(AllanKind kind, int alpha, size_t m, size_t N);

// Lag-1 autocorrelation noise identification of the rate y averaged over m
// samples: alpha in 2 .. -2, or false (fewer than 30 averages).
bool identify_noise(std::span<const double> rate, size_t m, int* alpha);

// The chi-square quantile of nu degrees of freedom at probability p (exact,
// Boost.Math); kept here for callers of the earlier interface.
double chi_square_quantile(double p, double nu);

}  // namespace ratebench::estimation
