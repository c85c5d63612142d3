#include "ratebench/estimation/allan.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <thread>
#include <tuple>

#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

bool parse_allan_kind(const std::string& name, AllanKind* kind) {
  if (name == "adev") {
    *kind = AllanKind::adev;
  } else if (name == "mdev") {
    *kind = AllanKind::mdev;
  } else if (name == "tdev" || name == "totdev") {
    *kind = AllanKind::tdev;
  } else {
    return false;
  }
  return true;
}

const char* allan_kind_name(AllanKind kind) {
  switch (kind) {
    case AllanKind::adev:
      return "adev";
    case AllanKind::mdev:
      return "mdev";
    case AllanKind::tdev:
      return "tdev";
  }
  return "adev";
}

bool AllanOptions::IsValid(std::string* why) const {
  if (per_octave < 1 || per_octave > 64 || min_clusters < 3 || !(confidence > 0.0 && confidence < 1.0) || threads < 0 ||
      threads > 64) {
    if (why) *why = "Allan options: per_octave in 1..64, min_clusters >= 3, confidence in (0, 1), threads in 0..64";
    return false;
  }
  for (size_t m : cluster_sizes) {
    if (m == 0) {
      if (why) *why = "Allan options: cluster sizes must be >= 1";
      return false;
    }
  }
  return true;
}

double chi_square_quantile(double p, double nu) { return chi_square_quantile_exact(p, nu); }

namespace {

// Sum over start points j in [b0, b1) of (th[j+2m] - 2 th[j+m] + th[j])^2.
// Four independent accumulators let the adds pipeline and vectorise (the
// order of a floating-point sum is fixed, so the compiler will not do this).
double second_difference_sum(const double* th, size_t m, size_t b0, size_t b1) {
  size_t j = b0;
  double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  const double* a = th;
  const double* b = th + m;
  const double* c = th + 2 * m;
  for (; j + 4 <= b1; j += 4) {
    const double d0 = (c[j] + a[j]) - 2.0 * b[j];
    const double d1 = (c[j + 1] + a[j + 1]) - 2.0 * b[j + 1];
    const double d2 = (c[j + 2] + a[j + 2]) - 2.0 * b[j + 2];
    const double d3 = (c[j + 3] + a[j + 3]) - 2.0 * b[j + 3];
    s0 += d0 * d0;
    s1 += d1 * d1;
    s2 += d2 * d2;
    s3 += d3 * d3;
  }
  for (; j < b1; ++j) {
    const double d = (c[j] + a[j]) - 2.0 * b[j];
    s0 += d * d;
  }
  return (s0 + s1) + (s2 + s3);
}

// Runs fn(begin, end, slot) on `threads` contiguous parts of [0, n).
template <typename Fn>
void parallel_parts(size_t n, int threads, Fn fn) {
  if (threads <= 1) {
    fn(size_t{0}, n, 0);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) {
    const size_t b = n * static_cast<size_t>(t) / static_cast<size_t>(threads);
    const size_t e = n * static_cast<size_t>(t + 1) / static_cast<size_t>(threads);
    pool.emplace_back([=] { fn(b, e, t); });
  }
  fn(size_t{0}, n / static_cast<size_t>(threads), 0);
  for (auto& th : pool) th.join();
}

// Fully overlapping Allan sums: sums[i] = sum_k d_k^2 at ms[i], k = 0 .. n - 2 m.
std::vector<double> adev_sums(const std::vector<double>& theta, const std::vector<size_t>& ms, int threads) {
  const size_t n = theta.size() - 1;
  const double* th = theta.data();
  constexpr size_t kBlock = 8192;
  constexpr size_t kBlockedM = 4096;
  size_t n_blocked = 0;
  while (n_blocked < ms.size() && ms[n_blocked] <= kBlockedM) ++n_blocked;
  std::vector<std::vector<double>> part(static_cast<size_t>(std::max(1, threads)), std::vector<double>(ms.size(), 0.0));
  parallel_parts(n, threads, [&](size_t p0, size_t p1, int slot) {
    std::vector<double>& sums = part[static_cast<size_t>(slot)];
    // Short clusters block by block: the block and the 2m after it stay in cache for all of them.
    for (size_t b0 = p0; b0 < p1; b0 += kBlock) {
      const size_t b1 = std::min(p1, b0 + kBlock);
      for (size_t i = 0; i < n_blocked; ++i) {
        const size_t end = n - 2 * ms[i] + 1;  // start points 0 .. n - 2m
        if (b0 >= end) continue;
        sums[i] += second_difference_sum(th, ms[i], b0, std::min(b1, end));
      }
    }
    for (size_t i = n_blocked; i < ms.size(); ++i) {
      const size_t end = std::min(p1, n - 2 * ms[i] + 1);
      if (p0 < end) sums[i] += second_difference_sum(th, ms[i], p0, end);
    }
  });
  std::vector<double> sums(ms.size(), 0.0);
  for (const auto& p : part) {
    for (size_t i = 0; i < ms.size(); ++i) sums[i] += p[i];
  }
  return sums;
}

// Modified Allan sums: sum_j (sum_{i=j}^{j+m-1} d_i)^2, j = 0 .. n - 3m + 1
// (N - 3m + 1 terms). The inner sum slides; it is recomputed from scratch
// every kRefresh steps so rounding cannot accumulate.
double mdev_sum(const double* th, size_t m, size_t j0, size_t j1) {
  const auto d = [th, m](size_t k) { return (th[k + 2 * m] + th[k]) - 2.0 * th[k + m]; };
  const size_t refresh = std::max<size_t>(65536, 4 * m);
  double total = 0.0;
  for (size_t a = j0; a < j1; a += refresh) {
    const size_t b = std::min(j1, a + refresh);
    double s = 0.0;
    for (size_t i = a; i < a + m; ++i) s += d(i);
    double acc = s * s;
    for (size_t j = a + 1; j < b; ++j) {
      s += d(j + m - 1) - d(j - 1);
      acc += s * s;
    }
    total += acc;
  }
  return total;
}

// Total variance sums over i = 1 .. N-2 of (x*_{i-m} - 2 x_i + x*_{i+m})^2.
double tdev_sum(const std::vector<double>& x, size_t m, size_t i0, size_t i1) {
  const size_t N = x.size();
  const auto xs = [&x, N](long j) {
    if (j < 0) return 2.0 * x[0] - x[static_cast<size_t>(-j)];
    if (j > static_cast<long>(N - 1)) return 2.0 * x[N - 1] - x[static_cast<size_t>(2 * static_cast<long>(N - 1) - j)];
    return x[static_cast<size_t>(j)];
  };
  double s = 0.0;
  const long lm = static_cast<long>(m);
  for (size_t i = i0; i < i1; ++i) {
    const long li = static_cast<long>(i);
    double d;
    if (i >= m && i + m <= N - 1) {
      d = (x[i - m] + x[i + m]) - 2.0 * x[i];
    } else {
      d = (xs(li - lm) + xs(li + lm)) - 2.0 * x[i];
    }
    s += d * d;
  }
  return s;
}

// Cumulants of Q = mean of M squares of s_k = sum_j g_j w_{k+j} (w white),
// over its expectation: kappa1 = 1, kappa2 = 2/M^2 sum_{j,k} rho(j-k)^2 (=
// 2 / edf), kappa3 = 8/M^3 sum_{i,j,k} rho(i-j) rho(j-k) rho(k-i); rho has
// support |l| < g.size(). M may be fractional (the scaled continuous limit).
struct Cumulants {
  double k2 = 0.0, k3 = 0.0;
};

Cumulants cumulants_from_filter(const std::vector<double>& g, double M) {
  const long L = static_cast<long>(g.size());
  std::vector<double> C(g.size(), 0.0);
  for (long l = 0; l < L; ++l) {
    double s = 0.0;
    for (long j = 0; j + l < L; ++j) s += g[static_cast<size_t>(j)] * g[static_cast<size_t>(j + l)];
    C[static_cast<size_t>(l)] = s;
  }
  Cumulants out;
  if (!(C[0] > 0.0)) return out;
  const auto rho = [&](long l) {
    l = l < 0 ? -l : l;
    return l < L ? C[static_cast<size_t>(l)] / C[0] : 0.0;
  };
  double s2 = 0.0;
  for (long l = -(L - 1); l < L; ++l) s2 += std::max(0.0, M - static_cast<double>(l < 0 ? -l : l)) * rho(l) * rho(l);
  double s3 = 0.0;
  for (long a = -(L - 1); a < L; ++a) {
    const double ra = rho(a);
    if (ra == 0.0) continue;
    for (long b = -(L - 1); b < L; ++b) {
      const long c = a + b;
      if (c <= -L || c >= L) continue;
      const long hi = std::max({0L, a, c}), lo = std::min({0L, a, c});
      const double count = M - static_cast<double>(hi - lo);
      if (count > 0.0) s3 += count * ra * rho(b) * rho(c);
    }
  }
  out.k2 = 2.0 * s2 / (M * M);
  out.k3 = 8.0 * s3 / (M * M * M);
  return out;
}

// The filter on y of one term, then on the noise's generating white sequence.
Cumulants cumulants_integer_type(AllanKind kind, int alpha, size_t m, double M) {
  std::vector<double> h;
  for (size_t i = 0; i < m; ++i) h.push_back(-1.0);
  for (size_t i = 0; i < m; ++i) h.push_back(1.0);
  if (kind == AllanKind::mdev) {  // box of m over the second differences
    std::vector<double> hm(h.size() + m - 1, 0.0);
    for (size_t i = 0; i < h.size(); ++i) {
      for (size_t k = 0; k < m; ++k) hm[i + k] += h[i];
    }
    h = hm;
  }
  std::vector<double> g;
  if (alpha == 2) {  // y = first difference of white phase
    g.assign(h.size() + 1, 0.0);
    for (size_t j = 0; j <= h.size(); ++j) g[j] = (j > 0 ? h[j - 1] : 0.0) - (j < h.size() ? h[j] : 0.0);
  } else if (alpha == 0) {
    g = h;
  } else {  // alpha == -2: y = running sum of white steps; g the tail sums of h (zero-sum, so finite)
    g.assign(h.size(), 0.0);
    double tail = 0.0;
    for (size_t j = h.size(); j-- > 0;) {
      tail += h[j];
      g[j] = tail;
    }
  }
  return cumulants_from_filter(g, M);
}

double edf_tdev(int alpha, size_t m, size_t n) {
  double b = 1.50, c = 0.0;  // white FM (and the PM types)
  if (alpha == -1) b = 1.168, c = 0.222;
  if (alpha <= -2) b = 0.927, c = 0.358;
  return std::max(0.5, b * static_cast<double>(n) / static_cast<double>(m) - c);
}

}  // namespace

namespace {

// The distribution of avar^ / avar for noise type alpha: its cumulants
// (flicker types: geometric means of the neighbouring integer types').
Cumulants estimator_cumulants(AllanKind kind, int alpha, size_t m, size_t N) {
  const double M = kind == AllanKind::adev ? static_cast<double>(N - 2 * m) : static_cast<double>(N - 3 * m + 1);
  constexpr size_t kExactM = 128;
  size_t mm = m;
  double MM = M;
  if (m > kExactM) {  // continuous limit: rho depends on l / m only
    mm = kExactM;
    MM = M * static_cast<double>(kExactM) / static_cast<double>(m);
  }
  alpha = std::clamp(alpha, -2, 2);
  // The same record length and cluster size recur (channels of one log,
  // Monte Carlo): remember the last few thousand.
  static std::mutex mutex;
  static std::map<std::tuple<int, int, size_t, double>, Cumulants> memo;
  const auto key = std::make_tuple(static_cast<int>(kind), alpha, mm, MM);
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = memo.find(key); it != memo.end()) return it->second;
  }
  Cumulants out;
  if (alpha == 1 || alpha == -1) {
    const Cumulants a = cumulants_integer_type(kind, alpha + 1, mm, MM);
    const Cumulants b = cumulants_integer_type(kind, alpha - 1, mm, MM);
    out = {std::sqrt(a.k2 * b.k2), std::sqrt(a.k3 * b.k3)};
  } else {
    out = cumulants_integer_type(kind, alpha, mm, MM);
  }
  std::lock_guard<std::mutex> lock(mutex);
  if (memo.size() > 4096) memo.clear();
  memo.emplace(key, out);
  return out;
}

}  // namespace

double allan_edf(AllanKind kind, int alpha, size_t m, size_t N) {
  if (kind == AllanKind::tdev) return edf_tdev(alpha, m, N - 1);
  const Cumulants c = estimator_cumulants(kind, alpha, m, N);
  return c.k2 > 0.0 ? 2.0 / c.k2 : 1.0;
}

namespace {

// The m-averages of the rate from the phase (the differences of theta; a
// common factor does not change an autocorrelation).
bool identify_noise_phase(const std::vector<double>& theta, size_t m, int* alpha) {
  const size_t K = (theta.size() - 1) / m;
  if (K < 30) return false;
  std::vector<double> z(K, 0.0);
  for (size_t j = 0; j < K; ++j) z[j] = theta[(j + 1) * m] - theta[j * m];
  // Remove a straight line (a rate ramp would read as random walk).
  {
    double st = 0, sz = 0, stt = 0, stz = 0;
    const double k = static_cast<double>(K);
    for (size_t j = 0; j < K; ++j) {
      const double t = static_cast<double>(j);
      st += t, sz += z[j], stt += t * t, stz += t * z[j];
    }
    const double slope = (k * stz - st * sz) / (k * stt - st * st), icpt = (sz - slope * st) / k;
    for (size_t j = 0; j < K; ++j) z[j] -= icpt + slope * static_cast<double>(j);
  }
  for (int d = 0;; ++d) {
    double mean = 0.0;
    for (double v : z) mean += v;
    mean /= static_cast<double>(z.size());
    double num = 0.0, den = 0.0;
    for (size_t i = 0; i < z.size(); ++i) {
      den += (z[i] - mean) * (z[i] - mean);
      if (i + 1 < z.size()) num += (z[i] - mean) * (z[i + 1] - mean);
    }
    const double r1 = den > 0.0 ? num / den : 0.0;
    const double rho = r1 / (1.0 + r1);
    if (rho < 0.25 || d >= 2) {
      *alpha = std::clamp(static_cast<int>(-std::lround(2.0 * rho)) - 2 * d, -2, 2);
      return true;
    }
    for (size_t i = 0; i + 1 < z.size(); ++i) z[i] = z[i + 1] - z[i];
    z.pop_back();
  }
}

}  // namespace

bool identify_noise(std::span<const double> y, size_t m, int* alpha) {
  std::vector<double> theta(y.size() + 1, 0.0);
  for (size_t i = 0; i < y.size(); ++i) theta[i + 1] = theta[i] + y[i];
  return identify_noise_phase(theta, m, alpha);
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
  const size_t m_max = n / o.min_clusters;
  std::vector<size_t> ms;
  if (!o.cluster_sizes.empty()) {
    ms = o.cluster_sizes;
    std::sort(ms.begin(), ms.end());
    ms.erase(std::unique(ms.begin(), ms.end()), ms.end());
    if (ms.back() > m_max) {
      return Error::bad_input("cluster size " + std::to_string(ms.back()) + " too long for " + std::to_string(n) +
                              " samples (at most " + std::to_string(m_max) + ")");
    }
  } else {
    for (int k = 0;; ++k) {
      const size_t m = static_cast<size_t>(std::floor(std::pow(2.0, static_cast<double>(k) / o.per_octave)));
      if (m > m_max) break;
      if (!ms.empty() && m == ms.back()) continue;
      ms.push_back(m);
    }
  }
  int threads = o.threads;
  if (threads == 0) threads = static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 2u));
  if (static_cast<double>(n) * static_cast<double>(ms.size()) < 4e6) threads = 1;  // not worth a thread

  const size_t N = n + 1;  // phase points
  std::vector<double> sums(ms.size(), 0.0);
  std::vector<size_t> terms(ms.size(), 0);
  if (o.kind == AllanKind::adev) {
    sums = adev_sums(theta, ms, threads);
    for (size_t i = 0; i < ms.size(); ++i) terms[i] = N - 2 * ms[i];
  } else {
    for (size_t i = 0; i < ms.size(); ++i) {
      const size_t m = ms[i];
      const size_t count = o.kind == AllanKind::mdev ? N - 3 * m + 1 : N - 2;
      terms[i] = count;
      std::vector<double> part(static_cast<size_t>(threads), 0.0);
      parallel_parts(count, threads, [&](size_t b, size_t e, int slot) {
        part[static_cast<size_t>(slot)] =
            o.kind == AllanKind::mdev ? mdev_sum(theta.data(), m, b, e) : tdev_sum(theta, m, b + 1, e + 1);
      });
      for (double p : part) sums[i] += p;
    }
  }

  AllanCurve out;
  out.kind = o.kind;
  // Noise type per tau: identified where 30 averages exist, else the median
  // of the last octave that was identified.
  std::vector<int> alpha(ms.size(), 0);
  std::vector<bool> known(ms.size(), false);
  for (size_t i = 0; i < ms.size(); ++i) known[i] = identify_noise_phase(theta, ms[i], &alpha[i]);
  size_t last_known = ms.size();
  for (size_t k = 0; k < ms.size(); ++k) {
    if (known[k]) last_known = k;
  }
  int carried = 0;  // nothing identifiable (a very short record): white FM
  if (last_known < ms.size()) {
    std::vector<int> tail;
    for (size_t k = 0; k <= last_known; ++k) {
      if (known[k] && 2 * ms[k] >= ms[last_known]) tail.push_back(alpha[k]);
    }
    std::sort(tail.begin(), tail.end());
    carried = tail[tail.size() / 2];
  }
  for (size_t i = 0; i < ms.size(); ++i) {
    if (!known[i]) alpha[i] = carried;
  }
  const double p_lo = 0.5 * (1.0 - o.confidence), p_hi = 1.0 - p_lo;
  for (size_t i = 0; i < ms.size(); ++i) {
    const double m = static_cast<double>(ms[i]);
    const double tau = m * tau0;
    double var = 0.0;
    if (o.kind == AllanKind::mdev) {
      var = sums[i] / (2.0 * m * m * tau * tau * static_cast<double>(terms[i]));
    } else {
      var = sums[i] / (2.0 * tau * tau * static_cast<double>(terms[i]));
    }
    // var^ / var ~ a + b chi2(nu), its first three cumulants matched (a
    // plain chi-square with edf matches two; at a few degrees of freedom the
    // third matters: long-tau intervals of random-walk noise came out 5 %
    // too wide without it). The total deviation keeps SP 1065's chi-square.
    double edf = 1.0, a = 0.0, b = 1.0, nu = 1.0;
    if (o.kind == AllanKind::tdev) {
      edf = nu = edf_tdev(alpha[i], ms[i], n);
      b = 1.0 / edf;
    } else {
      const Cumulants c = estimator_cumulants(o.kind, alpha[i], ms[i], N);
      edf = 2.0 / c.k2;
      b = c.k3 / (4.0 * c.k2);
      nu = 8.0 * c.k2 * c.k2 * c.k2 / (c.k3 * c.k3);
      a = 1.0 - b * nu;
    }
    out.tau_s.push_back(tau);
    out.m.push_back(ms[i]);
    out.adev.push_back(std::sqrt(var));
    out.edf.push_back(edf);
    out.alpha.push_back(alpha[i]);
    out.alpha_identified.push_back(known[i]);
    out.terms.push_back(terms[i]);
    const double q_hi = a + b * chi_square_quantile_exact(p_hi, nu);
    const double q_lo = a + b * chi_square_quantile_exact(p_lo, nu);
    out.adev_lo.push_back(std::sqrt(var / q_hi));
    out.adev_hi.push_back(q_lo > 0.0 ? std::sqrt(var / q_lo) : std::numeric_limits<double>::infinity());
  }
  return out;
}

}  // namespace ratebench::estimation
