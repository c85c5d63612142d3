#include "ratebench/estimation/statistics.h"

#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/fisher_f.hpp>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <boost/math/special_functions/beta.hpp>
#include <cassert>
#include <cmath>
#include <complex>
#include <limits>
#include <unsupported/Eigen/FFT>

namespace ratebench::estimation {

namespace {

// Sokal's windowed integrated autocorrelation time, rho from an FFT of the
// zero-padded, mean-removed series (O(n log n)).
double tau_int(const std::vector<double>& x) {
  const size_t n = x.size();
  if (n < 4) return 1.0;
  double mean = 0.0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(n);
  size_t nfft = 1;
  while (nfft < 2 * n) nfft <<= 1;
  std::vector<double> buf(nfft, 0.0);
  for (size_t i = 0; i < n; ++i) buf[i] = x[i] - mean;
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> spec;
  fft.fwd(spec, buf);
  for (auto& c : spec) c = std::complex<double>(std::norm(c), 0.0);
  std::vector<double> acf;
  fft.inv(acf, spec);
  if (!(acf[0] > 0.0)) return 1.0;
  double t = 1.0;
  for (size_t l = 1; l < n / 2; ++l) {
    t += 2.0 * acf[l] / acf[0];
    if (static_cast<double>(l) >= 5.0 * t) break;
  }
  return std::max(1.0, t);
}

SeriesMean batch_mean(const std::vector<double>& x, int batches) {
  SeriesMean out;
  const size_t n = x.size();
  if (n == 0) return out;
  for (double v : x) out.mean += v;
  out.mean /= static_cast<double>(n);
  double ss = 0.0;
  for (double v : x) ss += (v - out.mean) * (v - out.mean);
  out.std = std::sqrt(ss / std::max(1.0, static_cast<double>(n) - 1.0));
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

}  // namespace ratebench::estimation
