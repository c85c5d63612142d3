#include "ratebench/estimation/statistics.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace ratebench::estimation {

TriadMean triad_mean(std::span<const ImuSample> samples, bool gyro, int batches) {
  assert(batches >= 2);
  TriadMean out;
  out.n = samples.size();
  if (samples.empty()) return out;
  const auto get = [gyro](const ImuSample& s) -> const Eigen::Vector3d& { return gyro ? s.omega_b_radps : s.f_b_mps2; };
  for (const auto& s : samples) out.mean += get(s);
  const double n = static_cast<double>(samples.size());
  out.mean /= n;
  Eigen::Vector3d ss = Eigen::Vector3d::Zero();
  for (const auto& s : samples) ss += (get(s) - out.mean).cwiseAbs2();
  out.std = (ss / std::max(1.0, n - 1.0)).cwiseSqrt();
  const size_t per = samples.size() / static_cast<size_t>(batches);
  if (per < 2) {
    out.sigma_mean = out.std / std::sqrt(n);
    return out;
  }
  // Batch means over the first batches*per samples.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum2 = Eigen::Vector3d::Zero();
  for (int b = 0; b < batches; ++b) {
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (size_t i = static_cast<size_t>(b) * per; i < static_cast<size_t>(b + 1) * per; ++i) m += get(samples[i]);
    m /= static_cast<double>(per);
    sum += m;
    sum2 += m.cwiseAbs2();
  }
  const double B = batches;
  const Eigen::Vector3d var_batch = ((sum2 - sum.cwiseAbs2() / B) / (B - 1.0)).cwiseMax(0.0);
  // Scale from batch-mean variance to the variance of the mean of all n samples.
  out.sigma_mean = (var_batch / B * (B * static_cast<double>(per) / n)).cwiseSqrt();
  return out;
}

namespace {

double beta_continued_fraction(double a, double b, double x) {
  constexpr int kMaxIter = 300;
  constexpr double kEps = 1e-15, kTiny = 1e-300;
  const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
  double c = 1.0, d = 1.0 - qab * x / qap;
  if (std::abs(d) < kTiny) d = kTiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= kMaxIter; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
    d = 1.0 + aa * d;
    if (std::abs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
    d = 1.0 + aa * d;
    if (std::abs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < kEps) break;
  }
  return h;
}

}  // namespace

double incomplete_beta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double lbeta = std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  const double front = std::exp(lbeta);
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_continued_fraction(a, b, x) / a;
  return 1.0 - front * beta_continued_fraction(b, a, 1.0 - x) / b;
}

double f_survival(double f, double d1, double d2) {
  if (!(f > 0.0)) return 1.0;
  return incomplete_beta(0.5 * d2, 0.5 * d1, d2 / (d2 + d1 * f));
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
  // chi-square quantiles by Wilson-Hilferty (as in allan.cc, within 1 % for n >= 3).
  Interval95 out;
  if (n < 2) return out;
  const double nu = static_cast<double>(n - 1);
  const auto chi2 = [nu](double z) {
    const double h = 2.0 / (9.0 * nu);
    const double v = 1.0 - h + z * std::sqrt(h);
    return nu * std::max(1e-12, v * v * v);
  };
  // z for the two tails: 1.959964 for 95 %.
  const double z = confidence >= 0.95 ? 1.959963984540054 : 1.0;
  out.lo = s * std::sqrt(nu / chi2(z));
  out.hi = s * std::sqrt(nu / chi2(-z));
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
