#include "ratebench/estimation/gauss_markov.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include "ratebench/estimation/chebyshev.h"
#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

bool GaussMarkovOptions::IsValid(std::string* why) const {
  if (!(lowpass_stopband_hz > 0.0 && max_lag_fraction > 0.0 && max_lag_fraction <= 0.5 && false_alarm > 0.0 &&
        false_alarm < 0.5)) {
    if (why) *why = "Gauss-Markov options: stopband > 0 Hz, max lag fraction in (0, 0.5], false alarm in (0, 0.5)";
    return false;
  }
  return true;
}

namespace {

// Below 20 true time constants the fitted tau comes out short (median 0.44
// of the truth at 10 tau, 0.58 at 15, 0.76 at 20, 0.89 at 50:
// tests/gauss_markov_test.cc), so the flag is set from the fitted, already
// shortened, tau, with a margin.
constexpr double kShortRecord = 60.0;

// What the estimator returns on average for a Gauss-Markov process over a
// record of length T: the sample mean removed takes its variance off every
// lag, and dividing by n rather than n - L scales lag L by (1 - L/T):
//   E[R^(L)] = (1 - L/T) (sigma^2 exp(-beta L) - var(mean)),
//   var(mean) = 2 sigma^2 / (beta T) (1 - (1 - exp(-beta T)) / (beta T)).
// Without this the fit shortens tau by tens of percent at T = 10 tau.
struct ExpResidual {
  double lag, r, w, T_s;
  template <typename T>
  bool operator()(const T* const p, T* res) const {
    // p[0] = log sigma^2, p[1] = log beta: both stay positive.
    const T s2 = exp(p[0]), beta = exp(p[1]);
    const T bT = beta * T(T_s);
    const T var_mean = T(2.0) * s2 / bT * (T(1.0) - (T(1.0) - exp(-bT)) / bT);
    res[0] = T(w) * ((T(1.0) - T(lag / T_s)) * (s2 * exp(-beta * T(lag)) - var_mean) - T(r));
    return true;
  }
};

// Bartlett's covariance of the biased autocovariance estimates at lags
// lo .. hi - 1 of n samples of a Gaussian process whose autocovariance is r
// (r[k] for k >= 0, zero past its end):
//   cov(r^(a), r^(b)) = 1/n sum_k [r(k) r(k + b - a) + r(k + b) r(k - a)].
Eigen::MatrixXd bartlett_covariance(const std::vector<double>& r, size_t lo, size_t hi, size_t n) {
  const long K = static_cast<long>(r.size()) - 1;
  const auto at = [&](long k) {
    k = k < 0 ? -k : k;
    return k <= K ? r[static_cast<size_t>(k)] : 0.0;
  };
  // sum_k r(k) r(k + d) for d = 0 .. 2 hi: the first sum at d = b - a, the second at d = a + b.
  std::vector<double> A(2 * hi, 0.0);
  for (size_t d = 0; d < A.size(); ++d) {
    double sum = 0.0;
    for (long k = -K; k <= K; ++k) sum += at(k) * at(k + static_cast<long>(d));
    A[d] = sum;
  }
  const size_t m = hi - lo;
  Eigen::MatrixXd C(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(m));
  for (size_t i = 0; i < m; ++i) {
    for (size_t j = i; j < m; ++j) {
      const double cv = (A[j - i] + A[2 * lo + i + j]) / static_cast<double>(n);
      C(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = cv;
      C(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) = cv;
    }
  }
  return C;
}

GaussMarkovFit not_identified(GaussMarkovFit f, std::string reason) {
  f.identified = false;
  f.reason = std::move(reason);
  f.tau_s = f.sigma = f.tau_sigma_limit_s = f.tau_sigma_s = f.sigma_sigma = std::numeric_limits<double>::quiet_NaN();
  return f;
}

}  // namespace

Result<GaussMarkovFit> fit_gauss_markov(std::span<const double> x, double fs, const GaussMarkovOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  ChebyshevOptions lp{o.lowpass_order, o.lowpass_stopband_db, o.lowpass_stopband_hz, fs};
  if (!lp.IsValid(&why)) return Error::bad_input("Gauss-Markov low-pass: " + why);
  const double T = static_cast<double>(x.size()) / fs;
  const double period = 1.0 / o.lowpass_stopband_hz;
  if (T < 20.0 * period) {
    return Error::bad_input("record too short for a Gauss-Markov fit: " + std::to_string(T) + " s; record at least " +
                            std::to_string(20.0 * period) + " s (and 5 to 10 time constants)");
  }
  double mean = 0.0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(x.size());
  std::vector<double> c(x.size());
  for (size_t i = 0; i < x.size(); ++i) c[i] = x[i] - mean;
  const std::vector<double> y = SosFilter::chebyshev2(lp).filtfilt(c);

  const size_t dec = std::max<size_t>(1, static_cast<size_t>(fs * period / 10.0));
  std::vector<double> d;
  for (size_t i = 0; i < y.size(); i += dec) d.push_back(y[i]);
  const double dt = static_cast<double>(dec) / fs;
  const size_t n = d.size();
  const size_t max_lag = std::max<size_t>(3, static_cast<size_t>(o.max_lag_fraction * static_cast<double>(n)));
  GaussMarkovFit out;
  const std::vector<double> sums = lagged_product_sums(d, max_lag);  // by FFT: O(n log n), not O(n max_lag)
  for (size_t L = 0; L < sums.size(); ++L) {
    out.lag_s.push_back(static_cast<double>(L) * dt);
    out.autocorrelation.push_back(sums[L] / static_cast<double>(n));  // biased estimator: lower variance at long lags
  }
  // The white noise inside the passband survives the low-pass, and its
  // autocorrelation rings (negative lobes) for a few filter periods; where
  // the white noise is much stronger than the drift that swamps the fit.
  // Its contribution is known: sigma_w^2 times the autocorrelation of the
  // zero-phase filter's impulse response. sigma_w^2 comes from first
  // differences of the raw signal (var(diff) = 2 sigma_w^2 for white noise;
  // the drift adds nothing measurable at one sample).
  double var_diff = 0.0;
  for (size_t i = 1; i < c.size(); ++i) var_diff += (c[i] - c[i - 1]) * (c[i] - c[i - 1]);
  const double var_white = 0.5 * var_diff / static_cast<double>(c.size() - 1);
  const size_t half = static_cast<size_t>(10.0 * period * fs);
  std::vector<double> impulse(2 * half + 1, 0.0);
  impulse[half] = 1.0;
  const std::vector<double> h = SosFilter::chebyshev2(lp).filtfilt(impulse);
  std::vector<double> rh;  // the filter's autocorrelation at the decimated lags
  for (size_t L = 0; L * dec < h.size(); ++L) {
    double s = 0.0;
    for (size_t i = 0; i + L * dec < h.size(); ++i) s += h[i] * h[i + L * dec];
    rh.push_back(s);
    if (L < out.lag_s.size()) out.autocorrelation[L] -= var_white * s;
  }
  // Is there correlated noise at all? Under white noise alone the estimates
  // at lags of one stopband period and beyond have mean 0 (its known part is
  // taken off above) and Bartlett's covariance under r = sigma_w^2 rh. The
  // statistic is the mean estimate over the lags from one to two stopband
  // periods, fixed before looking at the data (so there is no choice of lags
  // or of tau to inflate the false alarm), in sd of that white-noise-only
  // scatter (the error of sigma_w^2 included: var = 3 sigma_w^4 / N for
  // first differences of white noise). A drift with tau >= one period puts
  // at least exp(-2) of its variance there. A channel is identified only
  // where z exceeds the one-sided normal quantile of the false-alarm rate.
  const size_t first = std::min(out.lag_s.size() - 1, static_cast<size_t>(std::ceil(period / dt)));
  {
    const size_t hi = std::min(out.lag_s.size(), 2 * first + 1);
    std::vector<double> white(rh.size());
    for (size_t L = 0; L < rh.size(); ++L) white[L] = var_white * rh[L];
    const Eigen::MatrixXd C0 = bartlett_covariance(white, first, hi, n);
    const double m = static_cast<double>(hi - first);
    double mean_r = 0.0, mean_rh = 0.0;
    for (size_t L = first; L < hi; ++L) {
      mean_r += out.autocorrelation[L] / m;
      mean_rh += (L < rh.size() ? rh[L] : 0.0) / m;
    }
    const double var_mean_r =
        C0.sum() / (m * m) + 3.0 * var_white * var_white / static_cast<double>(c.size()) * mean_rh * mean_rh;
    out.correlation_z = mean_r / std::sqrt(var_mean_r);
    const double z_crit = normal_quantile(1.0 - o.false_alarm);
    if (!(out.correlation_z > z_crit)) {
      std::ostringstream text;
      text << std::setprecision(3)
           << "no correlated noise stands above the white noise: the autocorrelation at lags of " << out.lag_s[first]
           << "-" << out.lag_s[hi - 1] << " s is " << std::fixed << std::setprecision(2) << out.correlation_z
           << " sd of its white-noise-only scatter, under the " << z_crit << " of a " << std::defaultfloat
           << std::setprecision(3) << 100.0 * o.false_alarm
           << " % false alarm (the drift is too weak for this record: record longer, or lower the stopband)";
      return not_identified(std::move(out), text.str());
    }
  }
  // Fit over lags from one stopband period to about 2.5 time constants, the
  // first guess of tau being where R first falls to 1/e of its start. Past
  // that the estimate is mostly noise, and a wandering tail would drag the fit.
  const double r0 = out.autocorrelation[first];
  if (!(r0 > 0.0)) {
    return not_identified(std::move(out),
                          "no correlated noise stands above the white noise left in the low-pass band at one stopband "
                          "period: the drift is too weak to identify from this record (record longer, or lower the "
                          "stopband)");
  }
  size_t e_fold = first + 1;
  while (e_fold < out.lag_s.size() && out.autocorrelation[e_fold] > r0 / std::exp(1.0)) ++e_fold;
  if (e_fold >= out.lag_s.size()) {
    return not_identified(std::move(out),
                          "the correlation does not decay within the record: record longer (5 to 10 time constants)");
  }
  const size_t last =
      std::min(out.lag_s.size(), first + static_cast<size_t>(2.5 * static_cast<double>(e_fold - first)) + 1);
  if (last - first < 3) {
    return not_identified(std::move(out),
                          "the correlation dies out within one low-pass period: raise the stopband (--stopband)");
  }
  // Start from the e-folding lag.
  const double beta0 = 1.0 / std::max(dt, out.lag_s[e_fold] - out.lag_s[first]);
  double p[2] = {std::log(r0) + beta0 * out.lag_s[first], std::log(beta0)};
  ceres::Problem problem;
  for (size_t i = first; i < last; ++i) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ExpResidual, 1, 2>(
                                 new ExpResidual{out.lag_s[i], out.autocorrelation[i], 1.0 / r0, T}),
                             nullptr, p);
  }
  ceres::Solver::Options so;
  so.max_num_iterations = 100;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable())
    return not_identified(std::move(out), "the fit did not converge: " + summary.message);
  out.tau_s = 1.0 / std::exp(p[1]);
  out.sigma = std::sqrt(std::exp(p[0]));
  out.tau_sigma_limit_s = out.tau_s * std::sqrt(2.0 * out.tau_s / T);
  // The fit's covariance. The autocorrelation estimates at neighbouring lags
  // are strongly correlated, so the least-squares covariance of the fit
  // (independent residuals) would be far too small: the sandwich
  // (J'J)^-1 J' C J (J'J)^-1 with C Bartlett's covariance of the estimates
  // under the fitted model (the drift, and the white noise through the filter).
  {
    const double s2 = std::exp(p[0]), beta = std::exp(p[1]);
    const size_t reach = static_cast<size_t>(
        std::min<double>(static_cast<double>(n), 10.0 / (beta * dt) + static_cast<double>(rh.size() + last)));
    std::vector<double> model(reach + 1);
    for (size_t a = 0; a < model.size(); ++a) {
      model[a] = s2 * std::exp(-beta * static_cast<double>(a) * dt) + (a < rh.size() ? var_white * rh[a] : 0.0);
    }
    const size_t nf = last - first;
    Eigen::MatrixXd J(static_cast<Eigen::Index>(nf), 2);
    for (size_t i = first; i < last; ++i) {
      for (int k = 0; k < 2; ++k) {
        const double step = 1e-6;
        double q[2] = {p[0], p[1]}, rp, rm;
        q[k] += step;
        ExpResidual{out.lag_s[i], 0.0, 1.0, T}(q, &rp);
        q[k] -= 2.0 * step;
        ExpResidual{out.lag_s[i], 0.0, 1.0, T}(q, &rm);
        J(static_cast<Eigen::Index>(i - first), k) = (rp - rm) / (2.0 * step);
      }
    }
    const Eigen::MatrixXd C = bartlett_covariance(model, first, last, n);
    const Eigen::Matrix2d JtJ_inv = (J.transpose() * J).inverse();
    const Eigen::Matrix2d cov = JtJ_inv * J.transpose() * C * J * JtJ_inv;
    // tau = 1/beta, sigma = sqrt(s2): relative sigmas sd(log beta) and sd(log s2) / 2.
    out.tau_sigma_s = out.tau_s * std::sqrt(std::max(0.0, cov(1, 1)));
    out.sigma_sigma = out.sigma * 0.5 * std::sqrt(std::max(0.0, cov(0, 0)));
  }
  out.tau_short_record = T < kShortRecord * out.tau_s;
  if (!(std::isfinite(out.tau_s) && std::isfinite(out.sigma)))
    return not_identified(std::move(out), "the fit diverged");
  if (T < 5.0 * out.tau_s) {
    const double tau = out.tau_s;
    return not_identified(std::move(out), "the record of " + std::to_string(T) +
                                              " s is shorter than 5 time constants (the fit suggests tau ~ " +
                                              std::to_string(tau) + " s): record longer to identify it");
  }
  // The fit sees lags from one stopband period on, and its model leaves the
  // filter out, which holds only for a drift slower than the passband: a tau
  // shorter than one period is read off the tail of a decay the low-pass
  // shaped (on white noise alone such fits come out at a few seconds with
  // sigmas of hundreds of percent), not resolved.
  if (out.tau_s < period) {
    std::ostringstream text;
    text << std::setprecision(3) << "the fitted tau of " << out.tau_s
         << " s is shorter than one low-pass stopband period (" << period
         << " s), which this fit cannot resolve: raise the stopband (--stopband) above 1 / tau to identify a faster "
            "drift";
    return not_identified(std::move(out), text.str());
  }
  return out;
}

}  // namespace ratebench::estimation
