// IEEE 952 noise terms from an Allan deviation curve, with their
// uncertainty: a generalised least-squares fit whose weights are the full
// covariance of the Allan variance estimates (allan.h says how).

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <boost/math/quadrature/gauss.hpp>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <tuple>

#include "ratebench/estimation/allan.h"

namespace ratebench::estimation {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kTerms = 5;   // Q, N, B, K, R (the coefficients are their squares)
constexpr int kRandom = 3;  // N, B, K: the noises with a smooth generalised covariance (Q is a spike, R deterministic)
const double kFlicker = 2.0 * std::numbers::ln2 / std::numbers::pi;  // avar of flicker FM over B^2
constexpr double kFlatEdf = 8.0;

// Generalised covariance of the phase (seconds of lag t) per unit squared
// coefficient of N, B, K: second differences annihilate constants and
// straight lines, so these stand for the covariance in any such combination.
double generalised_covariance(int type, double t) {
  const double a = std::abs(t);
  switch (type) {
    case 0:
      return -0.5 * a;  // white FM: x a random walk, var of an increment N^2 |t|
    case 1:
      return a > 0.0 ? t * t * std::log(a) / (2.0 * std::numbers::pi) : 0.0;  // flicker FM
    default:
      return a * a * a / 12.0;  // random-walk FM
  }
}

constexpr std::array<double, 3> kC = {1.0, -2.0, 1.0};  // the second difference at 0, m, 2m

// The products of the cross-covariances of the second differences at
// cluster sizes a and b, summed over all pairs of start points:
//   S[t][u] = sum_l n(l) Gamma_t(l) Gamma_u(l), t, u in Q, N, B, K,
// l the start of b's difference less a's, n(l) the number of such pairs.
// And L[t] = sum_l n(l) Gamma_t(l): a ramp R adds R tau^2 to every second
// difference, so R^2 L / (M_a M_b) to the covariance (the cross term of
// the ramp and the noise, which dominates where the ramp does).
struct Block {
  std::array<std::array<double, 4>, 4> S{};
  std::array<double, 4> L{};
};

Block cross_sums(size_t a, size_t b, size_t Ma, size_t Mb, double tau0) {
  const double da = static_cast<double>(a), db = static_cast<double>(b);
  const double dMa = static_cast<double>(Ma), dMb = static_cast<double>(Mb);
  const auto count = [&](double l) { return std::max(0.0, std::min(dMa, dMb - l) - std::max(0.0, -l)); };
  const auto gamma = [&](double l, std::array<double, kRandom>* g) {
    g->fill(0.0);
    for (int p = 0; p < 3; ++p) {
      for (int q = 0; q < 3; ++q) {
        const double t = (l + q * db - p * da) * tau0;
        const double w = kC[static_cast<size_t>(p)] * kC[static_cast<size_t>(q)];
        for (int k = 0; k < kRandom; ++k) (*g)[static_cast<size_t>(k)] += w * generalised_covariance(k, t);
      }
    }
  };
  Block out;
  auto& S = out.S;
  const auto add = [&](double l, double weight) {
    std::array<double, kRandom> g;
    gamma(l, &g);
    const double w = weight * count(l);
    for (int t = 0; t < kRandom; ++t) {
      out.L[static_cast<size_t>(t + 1)] += w * g[static_cast<size_t>(t)];
      for (int u = 0; u <= t; ++u) S[t + 1][u + 1] += w * g[static_cast<size_t>(t)] * g[static_cast<size_t>(u)];
    }
  };
  // Breakpoints: where a covariance has a kink (the lags p a - q b), where
  // n(l) has one, and for flicker FM (whose Gamma decays as 1/l^2) a tail
  // on either side in growing steps.
  std::vector<double> bp;
  for (int p = 0; p < 3; ++p) {
    for (int q = 0; q < 3; ++q) bp.push_back(p * da - q * db);
  }
  const double lo_limit = -(dMa - 1.0), hi_limit = dMb - 1.0;  // n(l) > 0
  bp.push_back(0.0);
  bp.push_back(dMb - dMa);
  const double span = da + db;
  const double first = *std::min_element(bp.begin(), bp.end()), last = *std::max_element(bp.begin(), bp.end());
  for (double f = 1.0; f <= 16.0; f *= 2.0) {
    bp.push_back(first - f * span);
    bp.push_back(last + f * span);
  }
  for (double& v : bp) v = std::clamp(v, lo_limit, hi_limit);
  std::sort(bp.begin(), bp.end());
  bp.erase(std::unique(bp.begin(), bp.end()), bp.end());
  // Each piece [u, v) summed over its integer lags: directly when short,
  // else by an 8-point Gauss-Legendre integral with the Euler-Maclaurin end
  // correction (exact for the polynomial pieces of white and random-walk FM).
  using Gauss = boost::math::quadrature::gauss<double, 8>;
  for (size_t i = 0; i + 1 < bp.size(); ++i) {
    const double u = bp[i], v = bp[i + 1];
    if (v - u <= 48.0) {
      for (double l = u; l < v; l += 1.0) add(l, 1.0);
      continue;
    }
    const double half = 0.5 * (v - u), mid = 0.5 * (u + v);
    for (size_t k = 0; k < Gauss::abscissa().size(); ++k) {
      const double x = Gauss::abscissa()[k], w = Gauss::weights()[k] * half;
      if (x == 0.0) {
        add(mid, w);
      } else {
        add(mid + x * half, w);
        add(mid - x * half, w);
      }
    }
    add(u, 0.5);
    add(v, -0.5);
  }
  if (!bp.empty()) add(bp.back(), 1.0);
  // White PM: Gamma_Q(l) = sum of c_p c_q over the aligned points p a = l + q b, at those lags only.
  std::map<double, double> spikes;
  for (int p = 0; p < 3; ++p) {
    for (int q = 0; q < 3; ++q) spikes[p * da - q * db] += kC[static_cast<size_t>(p)] * kC[static_cast<size_t>(q)];
  }
  for (const auto& [l, gq] : spikes) {
    if (gq == 0.0 || l < lo_limit || l > hi_limit) continue;
    std::array<double, kRandom> g;
    gamma(l, &g);
    const double n = count(l);
    S[0][0] += n * gq * gq;
    out.L[0] += n * gq;
    for (int t = 0; t < kRandom; ++t) S[t + 1][0] += n * gq * g[static_cast<size_t>(t)];
  }
  for (int t = 0; t < 4; ++t) {
    for (int u = t + 1; u < 4; ++u) S[t][u] = S[u][t];
  }
  return out;
}

// The cross sums of every pair of taus of a curve. The same geometry recurs
// (the channels of one log, Monte Carlo records): the last few are kept.
struct Geometry {
  std::vector<size_t> m, M;
  double tau0 = 0.0;
  bool operator<(const Geometry& o) const { return std::tie(m, M, tau0) < std::tie(o.m, o.M, o.tau0); }
};

std::shared_ptr<const std::vector<Block>> cross_sums_of(const Geometry& g) {
  static std::mutex mutex;
  static std::map<Geometry, std::shared_ptr<const std::vector<Block>>> memo;
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = memo.find(g); it != memo.end()) return it->second;
  }
  const size_t n = g.m.size();
  auto blocks = std::make_shared<std::vector<Block>>(n * n);
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i; j < n; ++j) {
      (*blocks)[i * n + j] = cross_sums(g.m[i], g.m[j], g.M[i], g.M[j], g.tau0);
      (*blocks)[j * n + i] = (*blocks)[i * n + j];
    }
  }
  std::lock_guard<std::mutex> lock(mutex);
  if (memo.size() >= 16) memo.clear();
  memo.emplace(g, blocks);
  return blocks;
}

// A term from its squared coefficient x (with 1-sigma sx) and the factor
// term^2 = c x.
NoiseTermEstimate term_of(double x, double sx, double c) {
  NoiseTermEstimate t;
  if (x > 2.0 * sx && sx >= 0.0 && std::isfinite(x)) {
    t.resolved = true;
    t.value = std::sqrt(c * x);
    t.sigma = t.value * sx / (2.0 * x);
    t.upper_bound = kNaN;
    t.lo = std::sqrt(c * (x - sx));
    t.hi = std::sqrt(c * (x + sx));
  } else {
    t.resolved = false;
    t.value = std::sqrt(c * std::max(0.0, x));
    t.sigma = t.lo = t.hi = kNaN;
    t.upper_bound = std::sqrt(c * (std::max(0.0, x) + 2.0 * std::max(0.0, sx)));
  }
  return t;
}

}  // namespace

NoiseTerms fit_noise_terms(const AllanCurve& c) {
  NoiseTerms out;
  const size_t n = c.tau_s.size();
  if (n == 0 || c.m.size() != n || c.terms.size() != n || c.edf.size() != n) return out;
  const double tau0 = c.tau_s[0] / static_cast<double>(c.m[0]);

  size_t k_flat = 0, last_flat_eligible = 0;
  double flat_lo = kNaN, flat_hi = kNaN;
  // B from the curve's minimum, among the taus known to 8 degrees of
  // freedom or more (the last few taus scatter by tens of percent, and the
  // lowest of them would be taken for the floor).
  {
    size_t k = n;
    for (size_t i = 0; i < n; ++i) {
      if (c.edf[i] >= kFlatEdf && (k == n || c.adev[i] < c.adev[k])) k = i;
    }
    if (k == n) k = 0;
    size_t last_eligible = 0;
    for (size_t i = 0; i < n; ++i) {
      if (c.edf[i] >= kFlatEdf) last_eligible = i;
    }
    const double f = std::sqrt(kFlicker);
    out.B_flat_tau_s = c.tau_s[k];
    NoiseTermEstimate& b = out.B_flat;
    b.value = c.adev[k] / f;
    b.lo = c.adev_lo.size() == n ? c.adev_lo[k] / f : kNaN;
    b.hi = c.adev_hi.size() == n ? c.adev_hi[k] / f : kNaN;
    // A minimum is a floor when the curve is seen to rise after it: a later
    // well-known tau whose interval lies wholly above the minimum's. (White
    // noise alone keeps falling; the lowest of its scattered last points is
    // not a floor.) A floor that stays flat to the end is resolved below,
    // when the fit resolves a flicker term.
    bool rises = false;
    for (size_t i = k + 1; i <= last_eligible && i < n && std::isfinite(b.hi); ++i) {
      if (c.edf[i] >= kFlatEdf && c.adev_lo.size() == n && c.adev_lo[i] / f > b.hi) rises = true;
    }
    k_flat = k;
    last_flat_eligible = last_eligible;
    flat_lo = b.lo;
    flat_hi = b.hi;
    b.resolved = k < last_eligible && std::isfinite(b.hi) && rises;
    if (b.resolved) {
      b.sigma = 0.5 * (b.hi - b.lo);
      b.upper_bound = kNaN;
    } else {  // still falling at the longest tau that is well known: B is below this
      b.sigma = b.lo = b.hi = kNaN;
      b.upper_bound = b.value;
    }
  }

  // Basis: avar = A x, x = (Q^2, N^2, B^2, K^2, R^2).
  Eigen::MatrixXd A(n, kTerms);
  Eigen::VectorXd y(n);
  for (size_t i = 0; i < n; ++i) {
    const double t = c.tau_s[i], m = static_cast<double>(c.m[i]);
    const Eigen::Index r = static_cast<Eigen::Index>(i);
    A(r, 0) = 3.0 / (t * t);
    A(r, 1) = 1.0 / t;
    A(r, 2) = kFlicker;
    A(r, 3) = t / 3.0 * (1.0 + 1.0 / (2.0 * m * m));
    A(r, 4) = t * t / 2.0;
    y[r] = c.adev[i] * c.adev[i];
  }
  out.taus_used = n;
  if (n <= static_cast<size_t>(kTerms)) return out;  // nothing to fit with
  const auto blocks = cross_sums_of({c.m, c.terms, tau0});
  // The covariance of the Allan variances under the model x (its random terms, at least 0).
  const auto covariance = [&](const Eigen::VectorXd& x) {
    std::array<double, 4> v{};
    for (int t = 0; t < 4; ++t) v[static_cast<size_t>(t)] = std::max(0.0, x[t]);
    Eigen::MatrixXd S(n, n);
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = i; j < n; ++j) {
        const Block& b = (*blocks)[i * n + j];
        double s = 0.0, l = 0.0;
        for (int t = 0; t < 4; ++t) {
          for (int u = 0; u < 4; ++u) s += v[static_cast<size_t>(t)] * v[static_cast<size_t>(u)] * b.S[t][u];
          l += v[static_cast<size_t>(t)] * b.L[static_cast<size_t>(t)];
        }
        const double Mab = static_cast<double>(c.terms[i]) * static_cast<double>(c.terms[j]);
        const double cov =
            s / (2.0 * c.tau_s[i] * c.tau_s[i] * c.tau_s[j] * c.tau_s[j] * Mab) + std::max(0.0, x[4]) * l / Mab;
        S(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = cov;
        S(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) = cov;
      }
    }
    return S;
  };
  // Generalised least squares with S over the active columns: whiten by
  // the Cholesky factor of the correlation matrix (so that the scales of
  // far-apart taus do not matter), columns scaled to unit norm.
  std::array<bool, kTerms> active;
  active.fill(true);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(kTerms);
  Eigen::MatrixXd cov_x = Eigen::MatrixXd::Zero(kTerms, kTerms);
  double chi2 = 0.0;
  const auto gls = [&](const Eigen::MatrixXd& S) {
    std::vector<int> cols;
    for (int k = 0; k < kTerms; ++k) {
      if (active[static_cast<size_t>(k)]) cols.push_back(k);
    }
    const Eigen::Index p = static_cast<Eigen::Index>(cols.size());
    Eigen::VectorXd d = S.diagonal().cwiseSqrt();
    for (Eigen::Index i = 0; i < d.size(); ++i) d[i] = d[i] > 0.0 ? d[i] : 1e-300;
    Eigen::MatrixXd R = d.cwiseInverse().asDiagonal() * S * d.cwiseInverse().asDiagonal();
    R.diagonal().array() += 1e-9;  // keeps the factorisation of a nearly singular correlation safe
    const Eigen::LLT<Eigen::MatrixXd> llt(R);
    Eigen::MatrixXd Ap(static_cast<Eigen::Index>(n), p);
    for (Eigen::Index j = 0; j < p; ++j) Ap.col(j) = A.col(cols[static_cast<size_t>(j)]);
    const Eigen::MatrixXd Aw = llt.matrixL().solve(d.cwiseInverse().asDiagonal() * Ap);
    const Eigen::VectorXd yw = llt.matrixL().solve(d.cwiseInverse().asDiagonal() * y);
    const Eigen::VectorXd cs = Aw.colwise().norm().transpose();
    const Eigen::MatrixXd As = Aw * cs.cwiseInverse().asDiagonal();
    const Eigen::VectorXd xs = As.colPivHouseholderQr().solve(yw);
    const Eigen::MatrixXd cov_s = (As.transpose() * As).inverse();
    x.setZero();
    cov_x.setZero();
    for (Eigen::Index j = 0; j < p; ++j) {
      x[cols[static_cast<size_t>(j)]] = xs[j] / cs[j];
      for (Eigen::Index k = 0; k < p; ++k)
        cov_x(cols[static_cast<size_t>(j)], cols[static_cast<size_t>(k)]) = cov_s(j, k) / (cs[j] * cs[k]);
    }
    chi2 = (As * xs - yw).squaredNorm();
    return static_cast<double>(n) - static_cast<double>(p);
  };
  const auto fit = [&] {
    // First pass uncorrelated, var = 2 avar^2 / edf from the data; then
    // the model's own covariance, four times.
    Eigen::MatrixXd S = Eigen::MatrixXd::Zero(n, n);
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Index r = static_cast<Eigen::Index>(i);
      S(r, r) = 2.0 * y[r] * y[r] / c.edf[i];
    }
    gls(S);
    double dof = 0.0;
    for (int iter = 0; iter < 4; ++iter) dof = gls(covariance(x));
    out.chi2_per_dof = chi2 / dof;
    out.sigma_scale = std::sqrt(std::max(1.0, out.chi2_per_dof));
  };
  const auto sd = [&](int k) { return out.sigma_scale * std::sqrt(std::max(0.0, cov_x(k, k))); };
  NoiseTermEstimate* terms[kTerms] = {&out.Q_term, &out.N_term, &out.B_term, &out.K_term, &out.R_term};
  // Backward elimination: the term least resolved (x / sigma below 2) is
  // reported as a bound from the fit that had it, and the fit is made again
  // without it (a term consistent with 0 only blurs the others: Q and R,
  // B and K are nearly collinear over a short range of tau).
  for (;;) {
    fit();
    int worst = -1;
    double worst_z = 2.0;
    for (int k = 0; k < kTerms; ++k) {
      if (!active[static_cast<size_t>(k)]) continue;
      const double s = sd(k);
      const double z = s > 0.0 ? x[k] / s : (x[k] > 0.0 ? INFINITY : -INFINITY);
      if (z < worst_z) worst_z = z, worst = k;
    }
    if (worst < 0) break;
    *terms[worst] = term_of(x[worst], sd(worst), 1.0);
    active[static_cast<size_t>(worst)] = false;
    if (std::none_of(active.begin(), active.end(), [](bool a) { return a; })) break;
  }
  for (int k = 0; k < kTerms; ++k) {
    if (active[static_cast<size_t>(k)]) *terms[k] = term_of(x[k], sd(k), 1.0);
  }
  // A flat minimum that never turns up is still a floor when the fit finds
  // flicker noise there.
  if (!out.B_flat.resolved && out.B_term.resolved && std::isfinite(out.B_flat.upper_bound) && std::isfinite(flat_hi) &&
      k_flat < last_flat_eligible) {
    NoiseTermEstimate& b = out.B_flat;
    b.resolved = true;
    b.lo = flat_lo;
    b.hi = flat_hi;
    b.sigma = 0.5 * (b.hi - b.lo);
    b.upper_bound = kNaN;
  }
  // The legacy numbers: the estimate where resolved, else its upper bound
  // (never a value the data did not determine).
  const auto legacy = [](const NoiseTermEstimate& e) { return e.resolved ? e.value : e.upper_bound; };
  out.N = legacy(out.N_term);
  out.B = legacy(out.B_term);
  out.K = legacy(out.K_term);
  return out;
}

}  // namespace ratebench::estimation
