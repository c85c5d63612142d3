#include "ratebench/estimation/allan.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <tuple>
#include <utility>

#include "ratebench/core/large_array.h"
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
// Sixteen independent accumulators in vectors of four (the order of a
// floating-point sum is fixed, so the compiler will not reorder it on its
// own); compiled twice, for AVX2 and for the baseline, and chosen at load
// time. The same additions in the same order either way (no fused
// multiply-add: AVX2 alone does not have it), so the result does not depend
// on the machine. Not under ThreadSanitizer: the load-time resolver would
// run, instrumented, before its runtime starts (a crash at startup).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_THREAD__)
#define RATEBENCH_ALLAN_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define RATEBENCH_ALLAN_CLONES
#endif
// Four doubles at any double's alignment (GCC lets a vector alias its element type).
typedef double Vec4 __attribute__((vector_size(32), aligned(8)));

RATEBENCH_ALLAN_CLONES
double second_difference_sum(const double* th, size_t m, size_t b0, size_t b1) {
  const double* a = th;
  const double* b = th + m;
  const double* c = th + 2 * m;
#define load(p) (*reinterpret_cast<const Vec4*>(p))
  Vec4 s0 = {0, 0, 0, 0}, s1 = s0, s2 = s0, s3 = s0;
  size_t j = b0;
  for (; j + 16 <= b1; j += 16) {
    const Vec4 d0 = (load(c + j) + load(a + j)) - 2.0 * load(b + j);
    const Vec4 d1 = (load(c + j + 4) + load(a + j + 4)) - 2.0 * load(b + j + 4);
    const Vec4 d2 = (load(c + j + 8) + load(a + j + 8)) - 2.0 * load(b + j + 8);
    const Vec4 d3 = (load(c + j + 12) + load(a + j + 12)) - 2.0 * load(b + j + 12);
    s0 += d0 * d0;
    s1 += d1 * d1;
    s2 += d2 * d2;
    s3 += d3 * d3;
  }
  double tail = 0.0;
  for (; j < b1; ++j) {
    const double d = (c[j] + a[j]) - 2.0 * b[j];
    tail += d * d;
  }
  const Vec4 s = (s0 + s1) + (s2 + s3);
  return ((s[0] + s[1]) + (s[2] + s[3])) + tail;
#undef load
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
// Block by block over the start points, every cluster size within a block:
// the block and its neighbours stay in cache across cluster sizes, and for
// the long clusters one size's 2m stream is the next octave's m stream (4
// sizes later, m' = 2m or 2m + 1), so the phase is read from memory about
// once per cluster size instead of three times.
std::vector<double> adev_sums(std::span<const double> theta, const std::vector<size_t>& ms, int threads) {
  const size_t n = theta.size() - 1;
  const double* th = theta.data();
  constexpr size_t kBlock = 16384;
  std::vector<std::vector<double>> part(static_cast<size_t>(std::max(1, threads)), std::vector<double>(ms.size(), 0.0));
  parallel_parts(n, threads, [&](size_t p0, size_t p1, int slot) {
    std::vector<double>& sums = part[static_cast<size_t>(slot)];
    for (size_t b0 = p0; b0 < p1; b0 += kBlock) {
      const size_t b1 = std::min(p1, b0 + kBlock);
      for (size_t i = 0; i < ms.size(); ++i) {
        const size_t end = n - 2 * ms[i] + 1;  // start points 0 .. n - 2m
        if (b0 >= end) break;                  // ms ascend: the longer ones end earlier still
        sums[i] += second_difference_sum(th, ms[i], b0, std::min(b1, end));
      }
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
double tdev_sum(std::span<const double> x, size_t m, size_t i0, size_t i1) {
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

// What the cumulants need of the filter, apart from M: the weights of each
// count. s2 = sum_l (M - |l|)+ rho(l)^2 and s3 = sum_{a,b} (M - (hi - lo))+
// rho(a) rho(b) rho(a + b) are, grouped by d = |l| and d = hi - lo,
// sum_d (M - d)+ w2[d] and sum_d (M - d)+ w3[d]: one pass over the filter
// serves every record length.
struct FilterWeights {
  std::vector<double> w2, w3;  // empty: a zero filter
};

FilterWeights weights_from_filter(const std::vector<double>& g) {
  const long L = static_cast<long>(g.size());
  std::vector<double> C(g.size(), 0.0);
  for (long l = 0; l < L; ++l) {
    double s = 0.0;
    for (long j = 0; j + l < L; ++j) s += g[static_cast<size_t>(j)] * g[static_cast<size_t>(j + l)];
    C[static_cast<size_t>(l)] = s;
  }
  FilterWeights w;
  if (!(C[0] > 0.0)) return w;
  const auto rho = [&](long l) {
    l = l < 0 ? -l : l;
    return l < L ? C[static_cast<size_t>(l)] / C[0] : 0.0;
  };
  w.w2.assign(g.size(), 0.0);
  w.w3.assign(2 * g.size(), 0.0);
  for (long l = -(L - 1); l < L; ++l) w.w2[static_cast<size_t>(l < 0 ? -l : l)] += rho(l) * rho(l);
  for (long a = -(L - 1); a < L; ++a) {
    const double ra = rho(a);
    if (ra == 0.0) continue;
    for (long b = -(L - 1); b < L; ++b) {
      const long c = a + b;
      if (c <= -L || c >= L) continue;
      const long hi = std::max({0L, a, c}), lo = std::min({0L, a, c});
      w.w3[static_cast<size_t>(hi - lo)] += ra * rho(b) * rho(c);
    }
  }
  return w;
}

Cumulants cumulants_from_weights(const FilterWeights& w, double M) {
  Cumulants out;
  if (w.w2.empty()) return out;
  double s2 = 0.0, s3 = 0.0;
  for (size_t d = 0; d < w.w2.size(); ++d) s2 += std::max(0.0, M - static_cast<double>(d)) * w.w2[d];
  for (size_t d = 0; d < w.w3.size(); ++d) s3 += std::max(0.0, M - static_cast<double>(d)) * w.w3[d];
  out.k2 = 2.0 * s2 / (M * M);
  out.k3 = 8.0 * s3 / (M * M * M);
  return out;
}

// The filter on y of one term, then on the noise's generating white sequence.
std::vector<double> integer_type_filter(AllanKind kind, int alpha, size_t m) {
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
  return g;
}

Cumulants cumulants_integer_type(AllanKind kind, int alpha, size_t m, double M) {
  // One filter per (kind, type, cluster size), whatever the record length.
  static std::mutex mutex;
  static std::map<std::tuple<int, int, size_t>, std::shared_ptr<const FilterWeights>> memo;
  const auto key = std::make_tuple(static_cast<int>(kind), alpha, m);
  std::shared_ptr<const FilterWeights> w;
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = memo.find(key); it != memo.end()) w = it->second;
  }
  if (!w) {
    w = std::make_shared<const FilterWeights>(weights_from_filter(integer_type_filter(kind, alpha, m)));
    std::lock_guard<std::mutex> lock(mutex);
    if (memo.size() > 1024) memo.clear();
    memo.emplace(key, w);
  }
  return cumulants_from_weights(*w, M);
}

// Greenhall and Riley (2004), "Uncertainty of stability variances based on
// finite differences" (the edf algorithm NIST SP 1065 section 5.3 refers
// to), for the second-difference variances (d = 2): the generalised
// autocovariance of the power-law noise x ~ f^(alpha - 2) (eq. 7-9) and the
// basic sum (eq. 10). Used for the flicker types, whose filter is not finite;
// tests check it against the exact computation for the integer types.
double greenhall_sw(double t, int alpha) {
  const double a = std::abs(t);
  const double lg = a > 0.0 ? std::log(a) : 0.0;
  switch (alpha) {
    case 2:
      return -a;
    case 1:
      return t * t * lg;
    case 0:
      return a * a * a;
    case -1:
      return -t * t * t * t * lg;
    case -2:
      return -a * a * a * a * a;
    case -3:
      return t * t * t * t * t * t * lg;
    default:  // -4
      return a * a * a * a * a * a * a;
  }
}

// F = 0 stands for F infinite.
double greenhall_sx(double t, double F, int alpha) {
  if (F == 0.0) return greenhall_sw(t, alpha + 2);
  return F * F * (2.0 * greenhall_sw(t, alpha) - greenhall_sw(t - 1.0 / F, alpha) - greenhall_sw(t + 1.0 / F, alpha));
}

double greenhall_sz(double t, double F, int alpha) {
  return 6.0 * greenhall_sx(t, F, alpha) - 4.0 * greenhall_sx(t - 1.0, F, alpha) -
         4.0 * greenhall_sx(t + 1.0, F, alpha) + greenhall_sx(t - 2.0, F, alpha) + greenhall_sx(t + 2.0, F, alpha);
}

double greenhall_basic_sum(double J, double M, double S, double F, int alpha) {
  const double z0 = greenhall_sz(0.0, F, alpha), zj = greenhall_sz(J / S, F, alpha);
  double sum = z0 * z0 + (1.0 - J / M) * zj * zj;
  for (double j = 1.0; j < J; j += 1.0) {
    const double z = greenhall_sz(j / S, F, alpha);
    sum += 2.0 * (1.0 - j / M) * z * z;
  }
  return sum;
}

// Overlapping (adev) or modified (mdev) Allan variance over N phase points.
double edf_greenhall(AllanKind kind, int alpha, size_t m_size, size_t N_points) {
  constexpr double d = 2.0, J_max = 100.0;
  const double m = static_cast<double>(m_size), N = static_cast<double>(N_points);
  const bool modified = kind == AllanKind::mdev;
  const double F = modified ? 1.0 : m, S = m;
  const double L = m / F + m * d;
  const double M = 1.0 + std::floor(S * (N - L) / m);
  const double J = std::min(M, (d + 1.0) * S), r = M / S;
  if (!(M >= 1.0)) return 1.0;
  // Table 1 (modified) and Table 2 (unmodified) of the paper, d = 2: (a0, a1).
  const auto table = [&](double* a0, double* a1) {
    if (modified) {
      *a0 = alpha == 1 ? 0.997 : alpha == -1 ? 1.048 : alpha == 0 ? 1.033 : alpha == -2 ? 1.302 : 7.0 / 9.0;
      *a1 = alpha == 1 ? 0.616 : alpha == -1 ? 0.534 : alpha == 0 ? 0.607 : alpha == -2 ? 0.535 : 0.5;
    } else {
      *a0 = alpha == 1 ? 790.0 : alpha == -1 ? 0.852 : alpha == 0 ? 2.0 / 3.0 : alpha == -2 ? 1.079 : 35.0 / 18.0;
      *a1 = alpha == 1 ? 410.0 : alpha == -1 ? 0.375 : alpha == 0 ? 1.0 / 3.0 : alpha == -2 ? 0.368 : 1.0;
    }
  };
  double a0 = 0.0, a1 = 0.0;
  if (modified) {  // case 1
    const double z0 = greenhall_sz(0.0, 1.0, alpha);
    if (J <= J_max) return z0 * z0 * M / greenhall_basic_sum(J, M, S, 1.0, alpha);
    if (r > d + 1.0) {
      table(&a0, &a1);
      return r / (a0 - a1 / r);
    }
    return z0 * z0 * J_max / greenhall_basic_sum(J_max, J_max, J_max / r, 1.0, alpha);
  }
  if (alpha <= 0) {  // case 2
    if (J <= J_max) {
      // The paper's variant (a), F = m, models phase averaged over one
      // sample; point samples of the phase (sampled rate data: x the sum of
      // y) are its variant (b), F infinite, which also reproduces the exact
      // edf of white FM at m = 1.
      const double Fp = 0.0;
      const double z0 = greenhall_sz(0.0, Fp, alpha);
      return z0 * z0 * M / greenhall_basic_sum(J, M, S, Fp, alpha);
    }
    if (r > d + 1.0) {
      table(&a0, &a1);
      return r / (a0 - a1 / r);
    }
    const double z0 = greenhall_sz(0.0, 0.0, alpha);
    return z0 * z0 * J_max / greenhall_basic_sum(J_max, J_max, J_max / r, 0.0, alpha);
  }
  // alpha = 1 (case 3; white PM, alpha = 2, never reaches here: its filter is finite)
  const double b = 15.23 + 12.0 * std::log(m);  // Table 3, d = 2
  if (J <= J_max) {
    const double z0 = greenhall_sz(0.0, m, alpha);
    return z0 * z0 * M / greenhall_basic_sum(J, M, S, m, alpha);
  }
  if (r > d + 1.0) {
    table(&a0, &a1);
    return b * b * r / (a0 - a1 / r);
  }
  return b * b * J_max / greenhall_basic_sum(J_max, J_max, J_max / r, J_max / r, alpha);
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
  if (alpha == 1 || alpha == -1) {  // a chi-square of Greenhall's edf: kappa2 = 2 / edf, kappa3 = 8 / edf^2
    const double edf = edf_greenhall(kind, alpha, m, N);
    return {2.0 / edf, 8.0 / (edf * edf)};
  }
  return cumulants_integer_type(kind, alpha, mm, MM);
}

}  // namespace

double allan_edf_greenhall(AllanKind kind, int alpha, size_t m, size_t N) {
  return edf_greenhall(kind, std::clamp(alpha, -2, 2), m, N);
}

double allan_edf(AllanKind kind, int alpha, size_t m, size_t N) {
  if (kind == AllanKind::tdev) return edf_tdev(alpha, m, N - 1);
  const Cumulants c = estimator_cumulants(kind, alpha, m, N);
  return c.k2 > 0.0 ? 2.0 / c.k2 : 1.0;
}

namespace {

// The m-averages of the rate from the phase (the differences of theta; a
// common factor does not change an autocorrelation), streamed in one pass:
// no copy of the averages (at m = 1 that would be a copy of the record per
// tau) and one read of the phase per tau (at small m each pass reads the
// whole record from memory). z_j = theta[(j+1) m] - theta[j m], j < K, less
// its least-squares line r_j = z_j - (c + b j) (a rate ramp would read as
// random walk), differenced d times. The sums of z, j z, z^2, z_j z_{j+1}
// and of its first and second differences give every autocorrelation: the
// line's terms are expanded (r's first difference is z's less b, its second
// z's). The expansion cancels where a line dominates the noise by orders of
// magnitude, which costs digits the rounding to a noise type does not need.
struct Lag1Sums {
  double n = 0.0, sum = 0.0, sum2 = 0.0, lag = 0.0, first = 0.0, last = 0.0;
  // Lag-1 autocorrelation of v_i + shift (the sums are of v).
  double r1(double shift) const {
    const double s = sum + n * shift, s2 = sum2 + 2.0 * shift * sum + n * shift * shift;
    const double l = lag + shift * ((sum - last) + (sum - first)) + (n - 1.0) * shift * shift;
    const double f = first + shift, e = last + shift, mean = s / n;
    const double den = s2 - n * mean * mean;
    const double num = l - mean * ((s - e) + (s - f)) + (n - 1.0) * mean * mean;
    return den > 0.0 ? num / den : 0.0;
  }
};

// The sums over the cluster averages z_j = theta[(j+1) m] - theta[j m], j < K
// (times m), their first differences dz_j = z_{j+1} - z_j and second
// differences dd_j = dz_{j+1} - dz_j, with the lag-1 products of each. The
// z of a block are gathered first, then summed four at a time (the order of
// the additions does not matter here: they feed a rounded noise type).
struct ClusterSums {
  double sz = 0.0, stz = 0.0, szz = 0.0, slag = 0.0, s11 = 0.0, l1 = 0.0, s22 = 0.0, l2 = 0.0;
};

RATEBENCH_ALLAN_CLONES
ClusterSums cluster_sums(const double* theta, size_t m, size_t K) {
  constexpr size_t kBlock = 2048;
  double z[kBlock + 3];
  Vec4 sz = {0, 0, 0, 0}, stz = sz, szz = sz, slag = sz, s11 = sz, l1 = sz, s22 = sz, l2 = sz;
  ClusterSums tail;
  for (size_t j0 = 0; j0 < K; j0 += kBlock) {
    const size_t own = std::min(kBlock, K - j0), have = std::min(kBlock + 3, K - j0);
    const double* x = theta + j0 * m;
    for (size_t t = 0; t < have; ++t) z[t] = x[(t + 1) * m] - x[t * m];
    // Every term exists while j + 3 < K; the last three j lack some.
    const size_t full = have >= 3 ? std::min(own, have - 3) : 0;
    size_t t = 0;
    Vec4 jv = {static_cast<double>(j0), static_cast<double>(j0 + 1), static_cast<double>(j0 + 2),
               static_cast<double>(j0 + 3)};
    for (; t + 4 <= full; t += 4, jv += 4.0) {
      const Vec4 z0 = *reinterpret_cast<const Vec4*>(z + t), z1 = *reinterpret_cast<const Vec4*>(z + t + 1);
      const Vec4 z2 = *reinterpret_cast<const Vec4*>(z + t + 2), z3 = *reinterpret_cast<const Vec4*>(z + t + 3);
      const Vec4 dz0 = z1 - z0, dz1 = z2 - z1, dz2 = z3 - z2;
      const Vec4 dd0 = dz1 - dz0, dd1 = dz2 - dz1;
      sz += z0;
      stz += jv * z0;
      szz += z0 * z0;
      slag += z0 * z1;
      s11 += dz0 * dz0;
      l1 += dz0 * dz1;
      s22 += dd0 * dd0;
      l2 += dd0 * dd1;
    }
    for (; t < own; ++t) {
      const double j = static_cast<double>(j0 + t);
      tail.sz += z[t];
      tail.stz += j * z[t];
      tail.szz += z[t] * z[t];
      if (t + 1 >= have) continue;
      const double dz0 = z[t + 1] - z[t];
      tail.slag += z[t] * z[t + 1];
      tail.s11 += dz0 * dz0;
      if (t + 2 >= have) continue;
      const double dz1 = z[t + 2] - z[t + 1], dd0 = dz1 - dz0;
      tail.l1 += dz0 * dz1;
      tail.s22 += dd0 * dd0;
      if (t + 3 >= have) continue;
      tail.l2 += dd0 * ((z[t + 3] - z[t + 2]) - dz1);
    }
  }
  const auto h = [](const Vec4& v) { return (v[0] + v[1]) + (v[2] + v[3]); };
  tail.sz += h(sz);
  tail.stz += h(stz);
  tail.szz += h(szz);
  tail.slag += h(slag);
  tail.s11 += h(s11);
  tail.l1 += h(l1);
  tail.s22 += h(s22);
  tail.l2 += h(l2);
  return tail;
}

bool identify_noise_phase(const double* theta, size_t n_phase, size_t m, int* alpha) {
  const size_t K = (n_phase - 1) / m;
  if (K < 30) return false;
  const ClusterSums cs = cluster_sums(theta, m, K);
  const double sz = cs.sz, stz = cs.stz, szz = cs.szz, slag = cs.slag, s11 = cs.s11, l1 = cs.l1, s22 = cs.s22,
               l2 = cs.l2;
  const auto zk = [theta, m](size_t j) { return theta[(j + 1) * m] - theta[j * m]; };
  const double z0 = zk(0), z1 = zk(1), z2 = zk(2), z_prev = zk(K - 1), z_k2 = zk(K - 2), z_k3 = zk(K - 3);
  const double dz_prev = z_prev - z_k2, dd_prev = dz_prev - (z_k2 - z_k3);
  const double s1 = z_prev - z0, s2 = dz_prev - (z1 - z0);  // the differences' sums telescope
  const double k = static_cast<double>(K);
  const double st = k * (k - 1.0) / 2.0, stt = (k - 1.0) * k * (2.0 * k - 1.0) / 6.0;
  const double b = (k * stz - st * sz) / (k * stt - st * st), c = (sz - b * st) / k;
  // The residuals' sums: r_j = z_j - c - b j.
  const double zf = z0, zl = z_prev;  // first and last z
  // sum_{j<K-1} j z_{j+1} + sum_{j<K-1} (j+1) z_j: from stz, sz and the ends.
  const double tz_next = stz - sz + zf;                                       // sum_{j<K-1} j z_{j+1}
  const double tz_prev = stz + sz - k * zl;                                   // sum_{j<K-1} (j + 1) z_j
  const double s_t1 = (k - 1.0) * (k - 2.0) / 2.0;                            // sum_{j<K-1} j
  const double s_tt1 = (k - 2.0) * (k - 1.0) * (2.0 * k - 3.0) / 6.0 + s_t1;  // sum_{j<K-1} j (j + 1)
  Lag1Sums d0;
  d0.n = k;
  d0.sum = sz - k * c - b * st;
  d0.sum2 = szz - 2.0 * c * sz - 2.0 * b * stz + k * c * c + 2.0 * b * c * st + b * b * stt;
  // sum (z_j - c - b j)(z_{j+1} - c - b (j+1)), j < K-1
  d0.lag = slag - c * ((sz - zl) + (sz - zf)) - b * (tz_next + tz_prev) + (k - 1.0) * c * c +
           b * c * (2.0 * s_t1 + (k - 1.0)) + b * b * s_tt1;
  d0.first = zf - c;
  d0.last = zl - c - b * (k - 1.0);
  Lag1Sums d1{k - 1.0, s1, s11, l1, z1 - z0, 0.0};
  d1.last = dz_prev;
  Lag1Sums d2{k - 2.0, s2, s22, l2, (z2 - z1) - (z1 - z0), dd_prev};
  for (int d = 0;; ++d) {
    const double r1 = d == 0 ? d0.r1(0.0) : d == 1 ? d1.r1(-b) : d2.r1(0.0);
    const double rho = r1 / (1.0 + r1);
    if (rho < 0.25 || d >= 2) {
      *alpha = std::clamp(static_cast<int>(-std::lround(2.0 * rho)) - 2 * d, -2, 2);
      return true;
    }
  }
}

}  // namespace

bool identify_noise(std::span<const double> y, size_t m, int* alpha) {
  std::vector<double> theta(y.size() + 1, 0.0);
  for (size_t i = 0; i < y.size(); ++i) theta[i + 1] = theta[i] + y[i];
  return identify_noise_phase(theta.data(), theta.size(), m, alpha);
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
  LargeArray theta(n + 1);  // the phase: written once, read at every tau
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
    sums = adev_sums(std::span<const double>(theta.data(), theta.size()), ms, threads);
    for (size_t i = 0; i < ms.size(); ++i) terms[i] = N - 2 * ms[i];
  } else {
    for (size_t i = 0; i < ms.size(); ++i) {
      const size_t m = ms[i];
      const size_t count = o.kind == AllanKind::mdev ? N - 3 * m + 1 : N - 2;
      terms[i] = count;
      std::vector<double> part(static_cast<size_t>(threads), 0.0);
      parallel_parts(count, threads, [&](size_t b, size_t e, int slot) {
        part[static_cast<size_t>(slot)] =
            o.kind == AllanKind::mdev ? mdev_sum(theta.data(), m, b, e)
                                      : tdev_sum(std::span<const double>(theta.data(), theta.size()), m, b + 1, e + 1);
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
  for (size_t i = 0; i < ms.size(); ++i) known[i] = identify_noise_phase(theta.data(), theta.size(), ms[i], &alpha[i]);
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
