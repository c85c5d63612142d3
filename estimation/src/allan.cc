#include "ratebench/estimation/allan.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace ratebench::estimation {

bool AllanOptions::IsValid(std::string* why) const {
  if (per_octave < 1 || per_octave > 64 || stride_fraction < 0.0 || stride_fraction > 1.0 || min_clusters < 2) {
    if (why) *why = "Allan options: per_octave in 1..64, stride_fraction in 0..1, min_clusters >= 2";
    return false;
  }
  return true;
}

namespace {

// Inverse of the standard normal CDF (Acklam's rational approximation,
// relative error below 1.2e-9).
double normal_quantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  const double plow = 0.02425;
  if (p < plow) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - plow) return -normal_quantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

// NIST SP 1065 Table 5, overlapping Allan variance, white FM; N phase points.
double edf_white_fm(double N, double m) {
  const double e = (3.0 * (N - 1.0) / (2.0 * m) - 2.0 * (N - 2.0) / N) * 4.0 * m * m / (4.0 * m * m + 5.0);
  return std::max(1.0, e);
}

}  // namespace

double chi_square_quantile(double p, double nu) {
  const double z = normal_quantile(p);
  const double h = 2.0 / (9.0 * nu);
  const double v = 1.0 - h + z * std::sqrt(h);
  return nu * std::max(0.0, v * v * v);
}

Result<AllanCurve> allan_deviation(std::span<const double> rate, double tau0, const AllanOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  if (!(tau0 > 0.0)) return Error::bad_input("Allan deviation needs a positive sample interval");
  const size_t n = rate.size();
  if (n < 3 * o.min_clusters) {
    return Error::bad_input("record too short for an Allan deviation: " + std::to_string(n) +
                            " samples (record at least " + std::to_string(3 * o.min_clusters) +
                            ", and hours for bias instability)");
  }
  double mean = 0.0;
  for (double v : rate) mean += v;
  mean /= static_cast<double>(n);
  std::vector<double> theta(n + 1);
  theta[0] = 0.0;
  double acc = 0.0;
  for (size_t i = 0; i < n; ++i) {
    acc += (rate[i] - mean) * tau0;
    theta[i + 1] = acc;
  }
  AllanCurve out;
  const size_t m_max = n / o.min_clusters;  // at least min_clusters spans of tau... 2m <= n - (M-1)
  size_t last_m = 0;
  for (int k = 0;; ++k) {
    const size_t m = static_cast<size_t>(std::floor(std::pow(2.0, static_cast<double>(k) / o.per_octave)));
    if (m > m_max || 2 * m > n) break;
    if (m == last_m) continue;
    last_m = m;
    const size_t stride = std::max<size_t>(1, static_cast<size_t>(static_cast<double>(m) * o.stride_fraction));
    const size_t last = n - 2 * m;  // start points k = 0 .. last (theta has n + 1 points)
    double sum = 0.0;
    size_t count = 0;
    const double* th = theta.data();
    for (size_t j = 0; j <= last; j += stride) {
      const double d = th[j + 2 * m] - 2.0 * th[j + m] + th[j];
      sum += d * d;
      ++count;
    }
    const double tau = static_cast<double>(m) * tau0;
    const double avar = sum / (2.0 * tau * tau * static_cast<double>(count));
    const double edf = edf_white_fm(static_cast<double>(n + 1), static_cast<double>(m));
    out.tau_s.push_back(tau);
    out.m.push_back(m);
    out.adev.push_back(std::sqrt(avar));
    out.edf.push_back(edf);
    out.adev_lo.push_back(std::sqrt(avar * edf / chi_square_quantile(0.8415, edf)));
    out.adev_hi.push_back(std::sqrt(avar * edf / std::max(1e-300, chi_square_quantile(0.1585, edf))));
  }
  return out;
}

NoiseTerms fit_noise_terms(const AllanCurve& c) {
  // avar = x0 / tau + x1 + x2 tau with x >= 0, residuals relative to avar and
  // weighted by sqrt(edf): solve each subset of active terms, keep the best
  // feasible one (3 terms: 7 subsets).
  const size_t n = c.tau_s.size();
  NoiseTerms best_terms;
  double best = INFINITY;
  for (int mask = 1; mask < 8; ++mask) {
    std::vector<int> cols;
    for (int j = 0; j < 3; ++j) {
      if (mask & (1 << j)) cols.push_back(j);
    }
    Eigen::MatrixXd A(n, cols.size());
    Eigen::VectorXd y(n);
    for (size_t i = 0; i < n; ++i) {
      const double avar = c.adev[i] * c.adev[i];
      const double w = std::sqrt(c.edf[i]) / std::max(avar, 1e-300);
      const double basis[3] = {1.0 / c.tau_s[i], 1.0, c.tau_s[i]};
      for (size_t j = 0; j < cols.size(); ++j)
        A(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = w * basis[cols[j]];
      y[static_cast<Eigen::Index>(i)] = w * avar;
    }
    const Eigen::VectorXd x = A.colPivHouseholderQr().solve(y);
    if ((x.array() < 0.0).any()) continue;
    const double cost = (A * x - y).squaredNorm();
    if (cost < best) {
      best = cost;
      double full[3] = {0, 0, 0};
      for (size_t j = 0; j < cols.size(); ++j) full[cols[j]] = x[static_cast<Eigen::Index>(j)];
      best_terms.N = std::sqrt(full[0]);
      best_terms.B = std::sqrt(full[1] * std::numbers::pi / (2.0 * std::log(2.0)));
      best_terms.K = std::sqrt(3.0 * full[2]);
    }
  }
  return best_terms;
}

}  // namespace ratebench::estimation
