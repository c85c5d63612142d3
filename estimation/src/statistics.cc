#include "ratebench/estimation/statistics.h"

#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/fisher_f.hpp>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <boost/math/special_functions/beta.hpp>
#include <boost/math/special_functions/gamma.hpp>
#include <cassert>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <unsupported/Eigen/FFT>

namespace ratebench::estimation {

namespace {

// Sokal's windowed integrated autocorrelation time. The window usually
// closes within a few lags (5 tau_int), so the first lags are summed directly
// (O(n) each); a longer correlation takes every lag from one FFT of the
// zero-padded, mean-removed series (O(n log n)).
double tau_int(const std::vector<double>& x) {
  const size_t n = x.size();
  if (n < 4) return 1.0;
  double mean = 0.0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(n);
  std::vector<double> c(n);
  for (size_t i = 0; i < n; ++i) c[i] = x[i] - mean;
  const auto lag_sum = [&c, n](size_t l) {
    double s = 0.0;
    for (size_t i = 0; i + l < n; ++i) s += c[i] * c[i + l];
    return s;
  };
  constexpr size_t kDirectLags = 32;
  const double acf0 = lag_sum(0);
  if (!(acf0 > 0.0)) return 1.0;
  std::vector<double> acf;
  double t = 1.0;
  for (size_t l = 1; l < n / 2; ++l) {
    if (l == kDirectLags) acf = lagged_product_sums(c, n / 2);
    t += 2.0 * (l < kDirectLags ? lag_sum(l) : acf[l]) / acf0;
    if (static_cast<double>(l) >= 5.0 * t) break;
  }
  return std::max(1.0, t);
}

}  // namespace

std::vector<double> lagged_product_sums(std::span<const double> x, size_t max_lag) {
  const size_t n = x.size();
  if (n == 0) return {};
  max_lag = std::min(max_lag, n - 1);
  size_t nfft = 1;
  while (nfft < 2 * n) nfft <<= 1;  // no wrap-around: the padding is at least n
  std::vector<double> buf(nfft, 0.0);
  std::copy(x.begin(), x.end(), buf.begin());
  // inv() divides by nfft: the sums themselves. One per thread: it keeps
  // its twiddle factors per length between calls.
  thread_local Eigen::FFT<double> fft;
  std::vector<std::complex<double>> spec;
  fft.fwd(spec, buf);
  for (auto& c : spec) c = std::complex<double>(std::norm(c), 0.0);
  std::vector<double> acf;
  fft.inv(acf, spec);
  acf.resize(max_lag + 1);
  return acf;
}

namespace {

SeriesMean batch_mean(const std::vector<double>& x, int batches) {
  SeriesMean out;
  const size_t n = x.size();
  if (n == 0) return out;
  for (double v : x) out.mean += v;
  out.mean /= static_cast<double>(n);
  if (n < 2) {  // one value says nothing of its spread
    out.std = out.sigma_mean = std::numeric_limits<double>::quiet_NaN();
    out.sigma_reliable = false;
    return out;
  }
  double ss = 0.0;
  for (double v : x) ss += (v - out.mean) * (v - out.mean);
  out.std = std::sqrt(ss / (static_cast<double>(n) - 1.0));
  size_t B = static_cast<size_t>(std::max(0, batches));
  if (batches == 0) {
    out.correlation_samples = tau_int(x);
    const size_t len = static_cast<size_t>(std::ceil(10.0 * out.correlation_samples));
    B = n / std::max<size_t>(1, len);
    // Fewer than 10 independent batches: the sigma itself is uncertain by
    // more than 25 %, and a short record underestimates tau_int too.
    out.sigma_reliable = B >= 10;
    B = std::max<size_t>(B, 2);
    B = std::min<size_t>(B, 1000);  // more batches add nothing once they are independent
  }
  const size_t per = n / B;
  out.batches = static_cast<int>(B);
  if (per < 2) {
    out.sigma_mean = out.std / std::sqrt(static_cast<double>(n));
    return out;
  }
  // Batch means over the first B * per samples.
  double sum = 0.0, sum2 = 0.0;
  for (size_t b = 0; b < B; ++b) {
    double m = 0.0;
    for (size_t i = b * per; i < (b + 1) * per; ++i) m += x[i];
    m /= static_cast<double>(per);
    sum += m;
    sum2 += m * m;
  }
  const double Bd = static_cast<double>(B);
  const double var_batch = std::max(0.0, (sum2 - sum * sum / Bd) / (Bd - 1.0));
  // From the variance of a batch mean (per samples) to that of the mean of all n.
  out.sigma_mean = std::sqrt(var_batch * static_cast<double>(per) / static_cast<double>(n));
  return out;
}

}  // namespace

double integrated_correlation_samples(std::span<const double> x) {
  return tau_int(std::vector<double>(x.begin(), x.end()));
}

SeriesMean series_mean(std::span<const double> x) { return batch_mean(std::vector<double>(x.begin(), x.end()), 0); }

TriadMean triad_mean(std::span<const ImuSample> samples, bool gyro, int batches) {
  assert(batches == 0 || batches >= 2);
  TriadMean out;
  out.n = samples.size();
  if (samples.empty()) return out;
  out.batches_min = std::numeric_limits<int>::max();
  std::vector<double> x(samples.size());
  for (int a = 0; a < 3; ++a) {
    for (size_t i = 0; i < samples.size(); ++i) x[i] = gyro ? samples[i].omega_b_radps[a] : samples[i].f_b_mps2[a];
    const SeriesMean m = batch_mean(x, batches);
    out.mean[a] = m.mean;
    out.sigma_mean[a] = m.sigma_mean;
    out.std[a] = m.std;
    out.correlation_samples[a] = m.correlation_samples;
    out.batches_min = std::min(out.batches_min, m.batches);
    out.sigma_reliable = out.sigma_reliable && m.sigma_reliable;
  }
  return out;
}

double normal_quantile(double p) { return boost::math::quantile(boost::math::normal_distribution<double>(), p); }

double chi_square_quantile_exact(double p, double nu) {
  return boost::math::quantile(boost::math::chi_squared_distribution<double>(nu), p);
}

double student_t_quantile(double p, double nu) {
  return boost::math::quantile(boost::math::students_t_distribution<double>(nu), p);
}

double f_quantile(double p, double d1, double d2) {
  return boost::math::quantile(boost::math::fisher_f_distribution<double>(d1, d2), p);
}

double chi_square_survival(double x, double nu) {
  if (!(x > 0.0)) return 1.0;
  return boost::math::gamma_q(0.5 * nu, 0.5 * x);
}

double incomplete_beta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  return boost::math::ibeta(a, b, x);
}

double f_survival(double f, double d1, double d2) {
  if (!(f > 0.0)) return 1.0;
  return boost::math::cdf(boost::math::complement(boost::math::fisher_f_distribution<double>(d1, d2), f));
}

Anova one_way_anova(const std::vector<std::vector<double>>& groups) {
  Anova a;
  double grand = 0.0, N = 0.0, sum_n2 = 0.0;
  size_t k = 0;
  for (const auto& g : groups) {
    if (g.empty()) continue;
    ++k;
    for (double v : g) grand += v;
    N += static_cast<double>(g.size());
    sum_n2 += static_cast<double>(g.size() * g.size());
  }
  if (k < 2 || N <= static_cast<double>(k)) return a;
  grand /= N;
  double ssb = 0.0, ssw = 0.0;
  for (const auto& g : groups) {
    if (g.empty()) continue;
    double m = 0.0;
    for (double v : g) m += v;
    m /= static_cast<double>(g.size());
    ssb += static_cast<double>(g.size()) * (m - grand) * (m - grand);
    for (double v : g) ssw += (v - m) * (v - m);
  }
  a.df_between = static_cast<double>(k - 1);
  a.df_within = N - static_cast<double>(k);
  a.between_ms = ssb / a.df_between;
  a.within_ms = ssw / a.df_within;
  a.F = a.within_ms > 0.0 ? a.between_ms / a.within_ms : INFINITY;
  a.p_value = std::isfinite(a.F) ? f_survival(a.F, a.df_between, a.df_within) : 0.0;
  const double n0 = (N - sum_n2 / N) / a.df_between;  // effective group size (unequal groups)
  a.sigma_between = std::sqrt(std::max(0.0, (a.between_ms - a.within_ms) / n0));
  a.sigma_within = std::sqrt(a.within_ms);
  return a;
}

Interval95 std_interval(double s, size_t n, double confidence) {
  Interval95 out;
  if (n < 2 || !(confidence > 0.0 && confidence < 1.0)) {
    out.hi = std::numeric_limits<double>::infinity();
    return out;
  }
  const double nu = static_cast<double>(n - 1);
  const double tail = 0.5 * (1.0 - confidence);
  out.lo = s * std::sqrt(nu / chi_square_quantile_exact(1.0 - tail, nu));
  out.hi = s * std::sqrt(nu / chi_square_quantile_exact(tail, nu));
  return out;
}

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  LineFit f;
  const size_t n = std::min(x.size(), y.size());
  if (n < 2) return f;
  double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) mx += x[i], my += y[i];
  mx /= static_cast<double>(n);
  my /= static_cast<double>(n);
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < n; ++i) sxx += (x[i] - mx) * (x[i] - mx), sxy += (x[i] - mx) * (y[i] - my);
  if (sxx <= 0.0) {
    f.intercept = my;
    return f;
  }
  f.slope = sxy / sxx;
  f.intercept = my - f.slope * mx;
  if (n > 2) {
    double ss = 0;
    for (size_t i = 0; i < n; ++i) ss += std::pow(y[i] - f.intercept - f.slope * x[i], 2);
    f.sigma_slope = std::sqrt(ss / static_cast<double>(n - 2) / sxx);
  }
  return f;
}

WeightedLineFit fit_line_weighted(std::span<const double> x, std::span<const double> y,
                                  std::span<const double> sigma_y) {
  WeightedLineFit f;
  const size_t n = std::min(x.size(), y.size());
  f.n = n;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (n < 2) {
    f.intercept = f.slope = f.sigma_intercept = f.sigma_slope = nan;
    return f;
  }
  bool weighted = sigma_y.size() >= n;
  for (size_t i = 0; weighted && i < n; ++i) weighted = std::isfinite(sigma_y[i]) && sigma_y[i] > 0.0;
  // Normal equations in centred form (x about its weighted mean) for accuracy.
  double sw = 0, swx = 0, swy = 0;
  for (size_t i = 0; i < n; ++i) {
    const double w = weighted ? 1.0 / (sigma_y[i] * sigma_y[i]) : 1.0;
    sw += w, swx += w * x[i], swy += w * y[i];
  }
  const double xbar = swx / sw, ybar = swy / sw;
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < n; ++i) {
    const double w = weighted ? 1.0 / (sigma_y[i] * sigma_y[i]) : 1.0;
    sxx += w * (x[i] - xbar) * (x[i] - xbar), sxy += w * (x[i] - xbar) * (y[i] - ybar);
  }
  if (!(sxx > 0.0)) {
    f.intercept = f.slope = f.sigma_intercept = f.sigma_slope = nan;
    return f;
  }
  f.slope = sxy / sxx;
  f.intercept = ybar - f.slope * xbar;
  for (size_t i = 0; i < n; ++i) {
    const double r = y[i] - f.intercept - f.slope * x[i];
    f.chi2 += weighted ? r * r / (sigma_y[i] * sigma_y[i]) : r * r;
  }
  const double dof = static_cast<double>(n) - 2.0;
  // Variance scale: 1 for stated sigmas (inflated if the scatter exceeds
  // them), the residual variance for an unweighted fit (none for 2 points).
  double scale = 1.0;
  if (weighted) {
    if (dof > 0.0) scale = std::max(1.0, f.chi2 / dof);
  } else {
    scale = dof > 0.0 ? f.chi2 / dof : nan;
  }
  f.sigma_slope = std::sqrt(scale / sxx);
  f.sigma_intercept = std::sqrt(scale * (1.0 / sw + xbar * xbar / sxx));
  f.covariance = -scale * xbar / sxx;
  return f;
}

MeanStd mean_std(std::span<const double> x) {
  MeanStd m;
  m.n = x.size();
  if (x.empty()) return m;
  double sum = 0.0;
  for (double v : x) sum += v;
  m.mean = sum / static_cast<double>(x.size());
  if (x.size() >= 2) {
    double ss = 0.0;
    for (double v : x) ss += (v - m.mean) * (v - m.mean);
    m.std = std::sqrt(ss / static_cast<double>(x.size() - 1));
  }
  return m;
}

MeanStd circular_mean_std(std::span<const double> x, double period) {
  MeanStd m;
  m.n = x.size();
  if (x.empty() || !(period > 0.0)) return m;
  const double to_rad = 2.0 * std::numbers::pi / period;
  double s = 0.0, c = 0.0;
  for (double v : x) s += std::sin(v * to_rad), c += std::cos(v * to_rad);
  const double ref = std::atan2(s, c) / to_rad;
  std::vector<double> dev(x.size());
  for (size_t i = 0; i < x.size(); ++i) dev[i] = std::remainder(x[i] - ref, period);
  const MeanStd d = mean_std(dev);
  m.std = d.std;
  m.mean = std::fmod(std::fmod(ref + d.mean, period) + period, period);
  return m;
}

}  // namespace ratebench::estimation
