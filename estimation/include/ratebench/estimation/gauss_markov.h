#pragma once
// Gauss-Markov identification (the paper's Section 3): low-pass the signal to
// remove white noise (Chebyshev II, zero-phase), take the autocorrelation of
// what is left, and fit R(tau) = sigma^2 exp(-beta |tau|) (Eq. 12); the time
// constant is 1 / beta.
//
// The low-passed signal is decimated to about 10 samples per stopband period
// before the autocorrelation (by FFT, O(n log n): a record of 200 tau costs
// milliseconds). Lags shorter than one stopband period carry the residual
// white noise and are left out of the fit; lags beyond max_lag_fraction of
// the record are too noisy to use. The fit is a Ceres least-squares on
// (sigma^2, beta), started from a log-linear fit.
//
// Uncertainty: from a record of length T no estimator does better than about
// sqrt(2 tau / T) relative (docs/estimation.md); that limit is reported as
// tau_sigma_limit_s. The fit's own 1-sigma of tau and sigma (tau_sigma_s,
// sigma_sigma) is the sandwich covariance (J'J)^-1 J' C J (J'J)^-1 of the
// least-squares fit, C Bartlett's covariance of the autocorrelation
// estimates at the fitted lags under the fitted model (drift plus the white
// noise through the filter): the estimates at neighbouring lags are strongly
// correlated, which the plain least-squares covariance ignores. Monte Carlo
// at T = 200 tau (tests/gauss_markov_test.cc): it covers the truth 64 % (tau)
// and 73 % (sigma) of the time for a stated 68 %.
// Short records: the fitted tau is short below about 20 true tau (median
// 0.44 of the truth at 10 tau, 0.58 at 15, 0.76 at 20, 0.89 at 50; 0.99 at
// 200), more than the mean-removal correction in the fit accounts for; the
// stated sigma still covers 61-80 % of the time there. tau_short_record
// flags T < 60 fitted tau (set from the shortened tau, so a fit shortened
// below T / 60 escapes it). Not corrected.
// Identified only where the data show drift (docs/estimation.md): the mean
// autocorrelation over lags of one to two stopband periods, the white
// noise's known share taken off, must stand above its white-noise-only
// scatter (Bartlett) at the false-alarm rate (1 %: one-sided normal
// quantile 2.33; correlation_z is that statistic), and the fitted tau must
// be at least one stopband period (shorter is not resolved: the fit starts
// at that lag, and its model leaves the filter out). Without these a white
// channel was identified about half the time, with a tau under the period.
// Errors and "not identified" are different things. Bad options, or a record
// too short for the low-pass itself (20 stopband periods), are errors: the
// input is unusable. A channel whose drift cannot be identified from a usable
// record (no correlated noise above the white noise in the band, a tau under
// one stopband period, no decay
// within the record, a record shorter than 5 tau, a fit that does not
// converge) is a result with identified = false, the reason, and tau and
// sigma NaN (undetermined, never 0): drift shows on some axes and not on
// others, and one axis must not fail the rest.

#include <limits>
#include <span>
#include <string>
#include <vector>

#include "ratebench/core/result.h"

namespace ratebench::estimation {

struct GaussMarkovOptions {
  double lowpass_stopband_hz = 0.05;  // the paper's filter design frequency
  int lowpass_order = 6;
  double lowpass_stopband_db = 40.0;
  double max_lag_fraction = 0.2;  // fit lags up to this part of the record
  double false_alarm = 0.01;      // white noise alone is identified at most this often (see above)
  bool IsValid(std::string* why) const;
};

struct GaussMarkovFit {
  bool identified = true;
  std::string reason;  // why not, when identified is false
  double tau_s = 0.0;
  double sigma = 0.0;              // in the channel's unit
  double tau_sigma_limit_s = 0.0;  // the record-length limit on tau's 1-sigma
  double tau_sigma_s = 0.0;        // 1-sigma of tau_s from the fit's covariance (see above)
  double sigma_sigma = 0.0;        // 1-sigma of sigma
  bool tau_short_record = false;   // T < 60 fitted tau: the fitted tau is likely short (see above)
  double correlation_z = std::numeric_limits<double>::quiet_NaN();  // correlated noise in sd of white noise's scatter
  std::vector<double> lag_s;                                        // autocorrelation used (for plots)
  std::vector<double> autocorrelation;                              // unit^2
};

Result<GaussMarkovFit> fit_gauss_markov(std::span<const double> x, double sample_hz, const GaussMarkovOptions& options);

}  // namespace ratebench::estimation
