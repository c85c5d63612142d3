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

// Sum over j in [b0, b1), j a multiple of stride, of
// (th[j+2m] - 2 th[j+m] + th[j])^2; adds the number of terms to *count. Four
// independent accumulators let the adds pipeline and vectorise (the order of
// a floating-point sum is fixed, so the compiler will not do this itself).
double second_difference_sum(const double* th, size_t m, size_t stride, size_t b0, size_t b1, size_t* count) {
  size_t j = (b0 + stride - 1) / stride * stride;
  if (j >= b1) return 0.0;
  *count += (b1 - j + stride - 1) / stride;
  double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  if (stride == 1) {
    for (; j + 4 <= b1; j += 4) {
      const double d0 = th[j + 2 * m] - 2.0 * th[j + m] + th[j];
      const double d1 = th[j + 1 + 2 * m] - 2.0 * th[j + 1 + m] + th[j + 1];
      const double d2 = th[j + 2 + 2 * m] - 2.0 * th[j + 2 + m] + th[j + 2];
      const double d3 = th[j + 3 + 2 * m] - 2.0 * th[j + 3 + m] + th[j + 3];
      s0 += d0 * d0;
      s1 += d1 * d1;
      s2 += d2 * d2;
      s3 += d3 * d3;
    }
  }
  for (; j < b1; j += stride) {
    const double d = th[j + 2 * m] - 2.0 * th[j + m] + th[j];
    s0 += d * d;
  }
  return (s0 + s1) + (s2 + s3);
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
  // The cluster sizes, and their start-point strides.
  std::vector<size_t> ms, strides;
  for (int k = 0;; ++k) {
    const size_t m = static_cast<size_t>(std::floor(std::pow(2.0, static_cast<double>(k) / o.per_octave)));
    if (m > m_max || 2 * m > n) break;
    if (!ms.empty() && m == ms.back()) continue;
    ms.push_back(m);
    strides.push_back(std::max<size_t>(1, static_cast<size_t>(static_cast<double>(m) * o.stride_fraction)));
  }
  std::vector<double> sums(ms.size(), 0.0);
  std::vector<size_t> counts(ms.size(), 0);
  const double* th = theta.data();
  // Each cluster size reads all of theta. Up to kBlockedM, run them block by
  // block so that each block (and the 2m after it) is read from cache rather
  // than from memory once per cluster size; beyond, strides are long and the
  // passes short.
  constexpr size_t kBlock = 16384;
  constexpr size_t kBlockedM = 4096;
  size_t n_blocked = 0;
  while (n_blocked < ms.size() && ms[n_blocked] <= kBlockedM) ++n_blocked;
  for (size_t b0 = 0; b0 < n; b0 += kBlock) {
    for (size_t i = 0; i < n_blocked; ++i) {
      const size_t last = n - 2 * ms[i];  // start points 0 .. last (theta has n + 1 points)
      if (b0 > last) continue;
      sums[i] += second_difference_sum(th, ms[i], strides[i], b0, std::min(last + 1, b0 + kBlock), &counts[i]);
    }
  }
  for (size_t i = n_blocked; i < ms.size(); ++i) {
    sums[i] = second_difference_sum(th, ms[i], strides[i], 0, n - 2 * ms[i] + 1, &counts[i]);
  }
  for (size_t i = 0; i < ms.size(); ++i) {
    const double tau = static_cast<double>(ms[i]) * tau0;
    const double avar = sums[i] / (2.0 * tau * tau * static_cast<double>(counts[i]));
    const double edf = edf_white_fm(static_cast<double>(n + 1), static_cast<double>(ms[i]));
    out.tau_s.push_back(tau);
    out.m.push_back(ms[i]);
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
