// Known-orientation calibration (multiposition.h, part b): labelled static
// positions and turns, weighted least squares per sensor row with each
// equation's own noise, full covariance (docs/estimation.md).
#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>

#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/multiposition.h"
#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

std::optional<PositionSegment> parse_position_label(const std::string& label) {
  PositionSegment seg;
  seg.label = label;
  const auto axis_of = [](char c) -> std::optional<Eigen::Vector3d> {
    switch (c) {
      case 'x':
        return Eigen::Vector3d::UnitX();
      case 'y':
        return Eigen::Vector3d::UnitY();
      case 'z':
        return Eigen::Vector3d::UnitZ();
      default:
        return std::nullopt;
    }
  };
  if (label.rfind("rot:", 0) == 0) {
    // rot:AXIS:ANGLE_DEG
    if (label.size() < 7 || label[5] != ':') return std::nullopt;
    const auto axis = axis_of(label[4]);
    if (!axis) return std::nullopt;
    try {
      size_t used = 0;
      const std::string num = label.substr(6);
      const double deg = std::stod(num, &used);
      if (used != num.size() || !std::isfinite(deg) || deg == 0.0) return std::nullopt;
      seg.kind = PositionSegment::Kind::kTurn;
      seg.turn_axis_b = *axis;
      seg.turn_rad = units::deg_to_rad(deg);
      return seg;
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  if (label.size() < 2 || (label[0] != '+' && label[0] != '-')) return std::nullopt;
  const auto axis = axis_of(label[1]);
  if (!axis) return std::nullopt;
  seg.up_b = (label[0] == '+' ? 1.0 : -1.0) * *axis;
  if (label.size() > 2) {
    if (label[2] != '@') return std::nullopt;
    try {
      size_t used = 0;
      const std::string num = label.substr(3);
      seg.table_deg = std::stod(num, &used);
      if (used != num.size() || !std::isfinite(seg.table_deg)) return std::nullopt;
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  return seg;
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

// One equation of one sensor row: y = a . [K_k0 K_k1 K_k2 b_k] + noise, with
// variance var + extra_coef * s_g^2, s_g the scatter beyond the noise of the
// row's equations of group g: 0, the static means (rate units: drift), 1,
// the turns (angle units: positioning errors, a mounting that differs
// between the fixture's faces). Kept apart, the turns' misfit cannot
// de-weight the static means that set the bias.
// a = [x0 x1 x2, bias factor, drift factor]; the drift column (the bias's
// linear change over the record, about its middle) is used when the record
// has enough positions to spare it.
struct Row {
  Eigen::Matrix<double, 5, 1> a = Eigen::Matrix<double, 5, 1>::Zero();
  double y = 0.0;
  double var = 0.0;
  double extra_coef = 1.0;
  int group = 0;
  // A gyro equation of a chain whose heading is estimated: d is the
  // derivative of a's first three columns (the earth rate in body axes, or
  // the turn's true angle) with respect to that chain's heading.
  int chain = -1;
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  // The mounting (orientation chain) the equation was recorded in, and its
  // sensitivity to that mounting's misfit eps (a small rotation of the body
  // against the labels, rad): the equation moves by j . eps.
  int mount = -1;
  Eigen::Vector3d j = Eigen::Vector3d::Zero();
  // The bias drift's share: the equation reads wz times the drift's mean
  // over [w0_s, w1_s] (s from the record's start; wz 1 for a static mean,
  // the turn's duration for a turn; 0: none).
  double w0_s = 0.0, w1_s = 0.0, wz = 0.0;
};

// What the equations share beyond their own noise: each mounting's misfit
// eps ~ N(0, tau2 I) (rad^2), and the bias drift beyond its linear trend, a
// random walk of rate q (raw units^2 per second), so that positions minutes
// apart (a face's four, two faces in a row) share most of it. The random
// walk is taken about its duration-weighted mean over the static rows: the
// bias column then carries that mean (the turn-on bias plus the drift's
// mean over the positions), and the drift column the trend.
struct Mounting {
  double tau2 = 0.0, q = 0.0;
};

using Extra = std::array<double, 2>;  // the extra variance of each group

struct RowFit {
  Eigen::VectorXd p;
  Eigen::MatrixXd cov;
  Extra extra{0.0, 0.0};
  double q = 0.0;  // the drift's random-walk rate used (raw^2/s)
  double chi2 = 0.0;
  double reml = 0.0;             // restricted log-likelihood, -(log|V| + log|A' V^-1 A| + chi2) / 2
  Extra chi2_group{0.0, 0.0};    // chi^2 of each group's equations
  Extra expect_group{0.0, 0.0};  // what the noise makes it on average: the sum of (1 - leverage)
  bool ok = false;
};

// E[W_1 W_2] for the means W_i of a standard Wiener process over two
// intervals of one record: disjoint, the earlier one's middle; the same
// interval [a, b], a + (b - a) / 3.
double wiener_mean_cov(const Row& r1, const Row& r2, bool same) {
  if (same) return r1.w0_s + (r1.w1_s - r1.w0_s) / 3.0;
  return r1.w1_s <= r2.w0_s ? 0.5 * (r1.w0_s + r1.w1_s) : 0.5 * (r2.w0_s + r2.w1_s);
}

// The drift's share of the equations' covariance per unit rate q:
// wz_a wz_b cov(W_a - c'W, W_b - c'W), c the static rows' duration weights
// (the walk about its duration-weighted mean over the static positions).
Eigen::MatrixXd drift_structure(const std::vector<Row>& rows) {
  const auto n = static_cast<Eigen::Index>(rows.size());
  const auto row = [&rows](Eigen::Index i) -> const Row& { return rows[static_cast<size_t>(i)]; };
  Eigen::VectorXd c = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < n; ++i)
    if (row(i).wz != 0.0 && row(i).group == 0) c[i] = row(i).w1_s - row(i).w0_s;
  if (c.sum() > 0.0) c /= c.sum();
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index a = 0; a < n; ++a)
    for (Eigen::Index b = 0; b < n; ++b)
      if (row(a).wz != 0.0 && row(b).wz != 0.0) W(a, b) = wiener_mean_cov(row(a), row(b), a == b);
  const Eigen::VectorXd Wc = W * c;
  const double cWc = c.dot(Wc);
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index a = 0; a < n; ++a)
    for (Eigen::Index b = 0; b < n; ++b)
      if (row(a).wz != 0.0 && row(b).wz != 0.0) D(a, b) = row(a).wz * row(b).wz * (W(a, b) - Wc[a] - Wc[b] + cWc);
  return D;
}

// The equations' covariance V: each its own noise and its group's extra
// variance; within one mounting tau2 j_a . j_b (the shared misfit); and the
// drift's q times drift_structure (drift: it, computed already). Whitens M
// (a row per equation) in place by V's Cholesky factor; returns log|V| (NaN
// when V is not positive definite).
double whiten(const std::vector<Row>& rows, const Extra& extra, const Mounting& mt, Eigen::MatrixXd& M,
              const Eigen::MatrixXd* drift = nullptr) {
  const auto var_of = [&extra](const Row& r) { return r.var + r.extra_coef * extra[static_cast<size_t>(r.group)]; };
  const auto n = static_cast<Eigen::Index>(rows.size());
  const auto row = [&rows](Eigen::Index i) -> const Row& { return rows[static_cast<size_t>(i)]; };
  bool shared = false;
  for (const Row& r : rows)
    shared = shared || (mt.tau2 > 0.0 && r.mount >= 0 && r.j.squaredNorm() > 0.0) || (mt.q > 0.0 && r.wz != 0.0);
  double logdet = 0.0;
  if (!shared) {
    for (Eigen::Index i = 0; i < n; ++i) {
      M.row(i) /= std::sqrt(var_of(row(i)));
      logdet += std::log(var_of(row(i)));
    }
    return logdet;
  }
  Eigen::MatrixXd V = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index i = 0; i < n; ++i) V(i, i) = var_of(row(i));
  if (mt.tau2 > 0.0) {
    for (Eigen::Index a = 0; a < n; ++a)
      for (Eigen::Index b = 0; b < n; ++b)
        if (row(a).mount >= 0 && row(a).mount == row(b).mount) V(a, b) += mt.tau2 * row(a).j.dot(row(b).j);
  }
  if (mt.q > 0.0) V += mt.q * (drift ? *drift : drift_structure(rows));
  const Eigen::LLT<Eigen::MatrixXd> llt(V);
  if (llt.info() != Eigen::Success) return kNaN;
  M = llt.matrixL().solve(M);
  for (Eigen::Index a = 0; a < n; ++a) logdet += 2.0 * std::log(llt.matrixL()(a, a));
  return logdet;
}

// drift_info: also the restricted likelihood's Fisher information for
// x = log q at mt.q, I(x) = tr(P dV P dV) / 2 with dV = q D (D =
// drift_structure), P = V^-1 - V^-1 A (A' V^-1 A)^-1 A' V^-1 = L^-T (I -
// Q Q') L^-1 (L: V's Cholesky factor, Q: an orthonormal basis of L^-1 A).
RowFit solve_weighted(const std::vector<Row>& rows, const Extra& extra, int np, bool leverage = false,
                      const Mounting& mt = {}, double* drift_info = nullptr) {
  RowFit f;
  const auto m = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd D;
  if (drift_info) D = drift_structure(rows);
  Eigen::MatrixXd M(m, np + 1 + D.cols());
  for (Eigen::Index i = 0; i < m; ++i) {
    const Row& r = rows[static_cast<size_t>(i)];
    M.block(i, 0, 1, np + 1) << r.a.head(np).transpose(), r.y;
  }
  if (drift_info) M.rightCols(m) = D;
  const double logdet = whiten(rows, extra, mt, M, drift_info ? &D : nullptr);
  if (!std::isfinite(logdet)) return f;
  const Eigen::MatrixXd A = M.leftCols(np);
  const Eigen::VectorXd y = M.col(np);
  // Columns differ by orders of magnitude (rates of 1e-5 rad/s beside 1):
  // scale them before the rank test.
  const Eigen::VectorXd cn = A.colwise().norm().transpose().cwiseMax(1e-300);
  const Eigen::MatrixXd As = A * cn.cwiseInverse().asDiagonal();
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(As);
  qr.setThreshold(1e-10);
  if (m <= np || qr.rank() < np) return f;
  const Eigen::VectorXd ps = qr.solve(y);
  f.p = ps.cwiseQuotient(cn);
  const Eigen::MatrixXd Ninv = (As.transpose() * As).inverse();
  f.cov = cn.cwiseInverse().asDiagonal() * Ninv * cn.cwiseInverse().asDiagonal();
  const Eigen::VectorXd e = As * ps - y;
  f.chi2 = e.squaredNorm();
  double logdet_normal = 0.0;  // log|A' V^-1 A| = log|As' As| + 2 sum log cn
  for (Eigen::Index i = 0; i < np; ++i)
    logdet_normal += 2.0 * (std::log(std::abs(qr.matrixR()(i, i))) + std::log(cn[i]));
  f.reml = -0.5 * (logdet + logdet_normal + f.chi2);
  for (Eigen::Index i = 0; i < m; ++i)
    f.chi2_group[static_cast<size_t>(rows[static_cast<size_t>(i)].group)] += e[i] * e[i];
  if (leverage) {
    const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(m, np);
    for (Eigen::Index i = 0; i < m; ++i)
      f.expect_group[static_cast<size_t>(rows[static_cast<size_t>(i)].group)] += 1.0 - Q.row(i).squaredNorm();
  }
  if (drift_info) {
    Eigen::MatrixXd X = M.rightCols(m).transpose();                // D L^-T
    if (!std::isfinite(whiten(rows, extra, mt, X, &D))) return f;  // L^-1 D L^-T
    const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(m, np);
    X -= Q * (Q.transpose() * X);  // (I - Q Q') X ...
    X -= (X * Q) * Q.transpose();  // ... (I - Q Q')
    *drift_info = 0.5 * mt.q * mt.q * X.squaredNorm();
  }
  f.extra = extra;
  f.q = mt.q;
  f.ok = std::isfinite(f.chi2) && f.cov.allFinite();
  return f;
}

// The x that maximises l(x) over [lo, hi] (log scale of a variance: a
// grid of n + 1 points, then golden section about the best); -inf when
// x = -inf (the variance 0) is best.
template <class F>
double argmax_log(const F& l, double lo, double hi, int n) {
  double best = l(-std::numeric_limits<double>::infinity()), best_x = -std::numeric_limits<double>::infinity();
  for (int i = 0; i <= n; ++i) {
    const double x = lo + (hi - lo) * i / n, v = l(x);
    if (v > best) best = v, best_x = x;
  }
  if (!std::isfinite(best_x)) return best_x;
  const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = best_x - (hi - lo) / n, b = best_x + (hi - lo) / n;
  double x1 = b - gr * (b - a), x2 = a + gr * (b - a), l1 = l(x1), l2 = l(x2);
  for (int i = 0; i < 10; ++i) {
    if (l1 > l2) {
      b = x2, x2 = x1, l2 = l1;
      x1 = b - gr * (b - a), l1 = l(x1);
    } else {
      a = x1, x1 = x2, l1 = l2;
      x2 = a + gr * (b - a), l2 = l(x2);
    }
  }
  return std::max(l1, l2) >= best ? (l1 > l2 ? x1 : x2) : best_x;
}

// The scale of the drift's rate: the static means' typical variance per
// second (their median), or 0 when fewer than 4 static means carry it.
double drift_unit(const std::vector<Row>& rows) {
  std::vector<double> v;
  for (const Row& r : rows)
    if (r.wz != 0.0 && r.group == 0) v.push_back(r.var / (r.wz * r.wz));
  if (v.size() < 4) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// The drift's random-walk rate q that maximises the restricted likelihood
// of the rows (the rest held): from 1e-7 to 1e3 per second of the static
// means' typical variance, or 0.
double reml_drift_rate(const std::vector<Row>& rows, const Extra& extra, int np, const Mounting& mt) {
  const double unit = drift_unit(rows);
  if (!(unit > 0.0)) return 0.0;
  const auto l = [&](double x) {
    const RowFit f =
        solve_weighted(rows, extra, np, false, Mounting{mt.tau2, std::isfinite(x) ? unit * std::exp(x) : 0.0});
    return f.ok ? f.reml : -std::numeric_limits<double>::infinity();
  };
  const double x = argmax_log(l, std::log(1e-7), std::log(1e3), 10);
  return std::isfinite(x) ? unit * std::exp(x) : 0.0;
}

// The covariance of a row's parameters with the drift's rate not known but
// estimated (from a row's 18 to 45 equations: a handful of degrees of
// freedom, the rate of a row coming out at 0 now and then): the covariance
// at each rate averaged over the rate's posterior, plus the spread of the
// estimate over it about p (the REML rate's). The posterior is the
// restricted likelihood in x = log q times the reference (Jeffreys) prior
// sqrt(I(x)), proper because I vanishes where the drift is far below the
// noise. For a variance known to nu degrees of freedom this is the
// Student-t variance, nu / (nu - 2) times the plug-in one, so that
// e' C^-1 e keeps its chi-square mean. The plug-in covariance at the REML
// rate gave the 24-position fixture's accelerometers a Mahalanobis^2 of
// 15.2 against 12: the rows whose rate came out low had their biases (set
// by extrapolating the drift from the first or last faces) several sigmas
// off.
Eigen::MatrixXd drift_predictive_cov(const std::vector<Row>& rows, const Extra& extra, int np, const Mounting& mt,
                                     const Eigen::VectorXd& p, const Eigen::MatrixXd& plugin) {
  const double unit = drift_unit(rows);
  if (!(unit > 0.0)) return plugin;
  struct Point {
    double lp;
    Eigen::VectorXd p;
    Eigen::MatrixXd cov;
  };
  std::vector<Point> pts;
  double best = -std::numeric_limits<double>::infinity();
  const double lo = std::log(1e-7), hi = std::log(1e3);
  double h = kNaN;  // the step, set at the first rate evaluated
  const auto eval = [&](double x) {
    const Mounting at{mt.tau2, unit * std::exp(x)};
    double info = 0.0;
    const RowFit f = solve_weighted(rows, extra, np, false, at, &info);
    if (!f.ok || !(info > 0.0)) return -std::numeric_limits<double>::infinity();
    if (!std::isfinite(h)) h = std::clamp(0.7 / std::sqrt(info), 0.05, 0.5);
    const double lp = f.reml + 0.5 * std::log(info);
    best = std::max(best, lp);
    pts.push_back({lp, f.p, f.cov});
    return lp;
  };
  // From the posterior's mode (the REML rate, or at a rate of 0 the best
  // of a coarse scan) outwards until it has fallen by e^-8, in steps of 0.7
  // of its width there, 1 / sqrt(I) (at most 0.5).
  double x0 = mt.q > 0.0 ? std::log(mt.q / unit) : kNaN;
  if (!std::isfinite(x0)) {
    double top = -std::numeric_limits<double>::infinity();
    for (double x = lo; x <= hi; x += 1.5) {
      const double lp = eval(x);
      if (lp > top) top = lp, x0 = x;
    }
    pts.clear();
    best = -std::numeric_limits<double>::infinity();
    if (!std::isfinite(x0)) return plugin;
  }
  h = kNaN;
  if (!std::isfinite(eval(x0))) return plugin;
  for (const double dir : {-1.0, 1.0})
    for (double x = x0 + h * dir; x >= lo && x <= hi; x += h * dir)
      if (!(eval(x) > best - 8.0)) break;
  if (pts.empty() || !std::isfinite(best)) return plugin;
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(np, np);
  double wsum = 0.0;
  for (const Point& pt : pts) {
    const double w = std::exp(pt.lp - best);
    const Eigen::VectorXd dp = pt.p - p;
    C += w * (pt.cov + dp * dp.transpose());
    wsum += w;
  }
  C /= wsum;
  return C.allFinite() ? Eigen::MatrixXd(0.5 * (C + C.transpose())) : plugin;
}

// Weighted least squares with the weights the noise gives; when the
// residuals scatter more than the noise explains (chi^2 > dof: drift,
// positioning errors), an extra variance per group of equations is found
// so that each group's chi^2 is what the noise alone would give it (its
// share of the degrees of freedom, the sum of 1 - leverage over its
// equations; Paule-Mandel per group), and the covariance is that of the
// widened weights. It never narrows them.
// shared: this row's share of parameters common to the rows (estimated
// headings), taken from its degrees of freedom.
// mt: what the mountings add, held. drift: the static means' scatter is
// first the drift's random walk, its rate found by REML (mt.q ignored); the
// extra variances then only widen what it leaves unexplained.
// integrate: the caller takes the covariance over the drift rate's
// posterior (drift_predictive_cov), which covers a rate that came out low;
// the static means' extra variance, the plug-in's cover for it, is then
// left out (both together counted it twice: the 18-position tumble's
// accelerometer Mahalanobis^2 fell to 10.6).
RowFit fit_row(const std::vector<Row>& rows, int np, double shared = 0.0, Mounting mt = {}, bool drift = false,
               bool integrate = false) {
  if (drift) mt.q = reml_drift_rate(rows, Extra{0.0, 0.0}, np, mt);
  RowFit f = solve_weighted(rows, Extra{0.0, 0.0}, np, false, mt);
  if (!f.ok) return f;
  const double free = static_cast<double>(rows.size() - static_cast<size_t>(np));
  const double dof = free - shared;
  if (!(dof > 0.0) || f.chi2 <= dof) return f;
  Extra ex{0.0, 0.0};
  for (int round = 0; round < 3; ++round) {
    for (size_t g = 0; g < 2; ++g) {
      if (g == 0 && integrate) continue;
      double hi = 0.0;
      for (const Row& r : rows)
        if (static_cast<size_t>(r.group) == g) hi = std::max(hi, r.var / r.extra_coef);
      if (!(hi > 0.0)) continue;  // no equations in this group
      const RowFit at = solve_weighted(rows, ex, np, true, mt);
      if (!at.ok) return f;
      const double target = at.expect_group[g] * dof / free;
      const auto chi2_at = [&](double v) {
        Extra e = ex;
        e[g] = v;
        return solve_weighted(rows, e, np, false, mt).chi2_group[g];
      };
      if (at.chi2_group[g] <= target && ex[g] == 0.0) continue;
      // The turns' noise model is complete (ARW, the angle's sigma) unless a
      // misfit is there (a face's mounting on the fixture), and then it is
      // large: their extra variance starts only when their chi^2 is
      // significant at 5 %, so that chance scatter does not widen every
      // matrix sigma (Paule-Mandel's truncation at 0 biases it upwards).
      if (g == 1 && ex[g] == 0.0 && chi_square_survival(at.chi2_group[g], at.expect_group[g]) > 0.05) continue;
      double lo = 0.0;
      if (at.chi2_group[g] > target) {
        lo = ex[g];
        hi = std::max(hi, 4.0 * ex[g]);
        for (int i = 0; i < 200 && chi2_at(hi) > target; ++i) hi *= 4.0;
      } else {
        hi = ex[g];
        if (chi2_at(0.0) <= target) {
          ex[g] = 0.0;
          continue;
        }
      }
      for (int i = 0; i < 60; ++i) {
        const double mid = lo > 0.0 ? std::sqrt(lo * hi) : hi / 1024.0;
        if (chi2_at(mid) > target)
          lo = mid;
        else
          hi = mid;
        if (hi - lo < 1e-6 * hi) break;
      }
      ex[g] = hi;
    }
  }
  if (drift && ex[1] > 0.0 && ex[0] == 0.0) mt.q = reml_drift_rate(rows, ex, np, mt);  // the turns widened: q again
  RowFit out = solve_weighted(rows, ex, np, false, mt);
  return out.ok ? out : f;
}

// Three row fits into the calibration: K = raw per SI (row k = fits[k].p
// head), T = K^-1, the full covariance of [bias, T row-major] to first order
// (dT = -T dK T) and its marginals. joint: the covariance of the three
// rows' parameters together ([row 0 (np), row 1, row 2], from a fit with
// shared parameters), else each row's own (independent rows).
bool calibration_from_rows(const std::array<RowFit, 3>& fits, TriadCalibration& c,
                           const Eigen::MatrixXd* joint = nullptr, int np = 4) {
  Eigen::Matrix3d K;
  Eigen::Matrix<double, 12, 12> Cq = Eigen::Matrix<double, 12, 12>::Zero();  // [b, K row-major]
  const auto idx = [](int k, int i) { return i < 3 ? 3 + 3 * k + i : k; };   // [K_k0 K_k1 K_k2 b_k] -> Cq
  for (int k = 0; k < 3; ++k) {
    const RowFit& f = fits[static_cast<size_t>(k)];
    K.row(k) = f.p.head<3>().transpose();
    c.bias[k] = f.p[3];
    for (int i = 0; i < 4; ++i) {
      if (!joint) {
        for (int j = 0; j < 4; ++j) Cq(idx(k, i), idx(k, j)) = f.cov(i, j);
        continue;
      }
      for (int l = 0; l < 3; ++l)
        for (int j = 0; j < 4; ++j) Cq(idx(k, i), idx(l, j)) = (*joint)(k * np + i, l * np + j);
    }
  }
  if (!K.allFinite() || std::abs(K.determinant()) < 1e-300) return false;
  c.matrix = K.inverse();
  const Eigen::Matrix3d& T = c.matrix;
  Eigen::Matrix<double, 12, 12> J = Eigen::Matrix<double, 12, 12>::Zero();
  J.topLeftCorner<3, 3>().setIdentity();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) J(3 + 3 * i + j, 3 + 3 * k + l) = -T(i, k) * T(l, j);
  Eigen::Matrix<double, 12, 12> C = J * Cq * J.transpose();
  C = 0.5 * (C + C.transpose()).eval();
  c.covariance = C;
  for (int i = 0; i < 3; ++i) c.sigma_bias[i] = std::sqrt(std::max(0.0, C(i, i)));
  for (int i = 0; i < 9; ++i) c.sigma_matrix(i / 3, i % 3) = std::sqrt(std::max(0.0, C(3 + i, 3 + i)));
  c.fitted = true;
  return true;
}

// How well the covariance is known. The covariance is the plug-in one at
// the variance components' estimates (the misfit tau2, each row's drift rate
// where it is not integrated over, the extra variances), which keeps E[e^2]
// = E[sigma^2]: it is unbiased. What it does not say is that those
// components come from few degrees of freedom (tau2 from about 6 on the
// fixture), so that e / sigma is Student t and e' C^-1 e is 12 F(12, nu),
// whose mean 12 nu / (nu - 2) is above chi-square's 12. Integrating tau2
// over its posterior instead (as the drift rate is) would restore that mean
// but inflate every misfit-borne sigma by sqrt(nu / (nu - 2)), 1.22, with
// E[e^2] / E[sigma^2] then 0.67: a covariance too wide for a user who
// propagates it. So the covariance is kept and its degrees of freedom are
// reported (Satterthwaite): the components' log estimates have the
// covariance S = I^-1 of the restricted likelihood's Fisher information
// I_ab = tr(P S_a P S_b) / 2 (S_a = theta_a dV / dtheta_a, V the equations'
// covariance; from every row that informs them, tau2 from the
// accelerometers'), and a quadratic form u' C u with gradient g_a = u' G_a u
// (G_a = dC / dlog theta_a) has var 2 (u' C u)^2 / nu, so nu = 2 (u' C
// u)^2 / g' S g. Per parameter u is its unit vector; for the twelve
// together (Fai and Cornelius), u runs over the whitened eigenvectors of
// sum_a sd_a G_a (exact for one component), each with its nu_m, and
// E[e' C^-1 e] = sum_m nu_m / (nu_m - 2) =: 12 nu / (nu - 2) defines nu.
constexpr int kComponents = 16;  // [tau2, gyro rows' q (3), gyro rows' extras (3 x 2), accel q (3), accel extras (3)]
int comp_q(bool gyro, int k) { return (gyro ? 1 : 10) + k; }
int comp_extra(bool gyro, int k, int g) { return gyro ? 4 + 2 * k + g : 13 + k; }
using Theta = std::array<double, kComponents>;
using Cov12 = Eigen::Matrix<double, 12, 12>;

// One row's components [tau2, q, extra 0, extra 1] as shares of V
// (theta_a dV / dtheta_a), whitened: L^-1 S_a L^-T with V = L L'. Empty
// for a component at 0.
std::array<Eigen::MatrixXd, 4> whitened_shares(const std::vector<Row>& rows, const Extra& extra, const Mounting& mt) {
  const auto n = static_cast<Eigen::Index>(rows.size());
  const auto row = [&rows](Eigen::Index i) -> const Row& { return rows[static_cast<size_t>(i)]; };
  std::array<Eigen::MatrixXd, 4> S;
  if (mt.tau2 > 0.0) {
    S[0] = Eigen::MatrixXd::Zero(n, n);
    for (Eigen::Index a = 0; a < n; ++a)
      for (Eigen::Index b = 0; b < n; ++b)
        if (row(a).mount >= 0 && row(a).mount == row(b).mount) S[0](a, b) = mt.tau2 * row(a).j.dot(row(b).j);
  }
  const Eigen::MatrixXd D = drift_structure(rows);
  if (mt.q > 0.0) S[1] = mt.q * D;
  for (size_t g = 0; g < 2; ++g) {
    if (!(extra[g] > 0.0)) continue;
    S[2 + g] = Eigen::MatrixXd::Zero(n, n);
    for (Eigen::Index a = 0; a < n; ++a)
      if (static_cast<size_t>(row(a).group) == g) S[2 + g](a, a) = extra[g] * row(a).extra_coef;
  }
  for (Eigen::MatrixXd& m : S) {
    if (m.size() == 0) continue;
    if (!std::isfinite(whiten(rows, extra, mt, m, &D))) return {};
    m.transposeInPlace();
    if (!std::isfinite(whiten(rows, extra, mt, m, &D))) return {};
  }
  return S;
}

// The whitened design of one row alone (its parameters' columns).
Eigen::MatrixXd whitened_design(const std::vector<Row>& rows, const Extra& extra, const Mounting& mt, int np) {
  Eigen::MatrixXd M(static_cast<Eigen::Index>(rows.size()), np);
  for (size_t i = 0; i < rows.size(); ++i) M.row(static_cast<Eigen::Index>(i)) = rows[i].a.head(np).transpose();
  if (!std::isfinite(whiten(rows, extra, mt, M))) return {};
  return M;
}

// The restricted likelihood's Fisher information of the log components over
// independent blocks of rows (V block-diagonal), Aw the whitened design of
// all of them stacked (block-diagonal for rows fitted alone, joint with the
// headings): I_ab = tr(X_a X_b) / 2, X_a = (I - Q Q') W_a (I - Q Q'), Q an
// orthonormal basis of Aw. blocks: each block's whitened shares and the
// components they are.
struct ShareBlock {
  std::array<Eigen::MatrixXd, 4> W;
  std::array<int, 4> comp;
  Eigen::Index n = 0;  // its equations
};
Eigen::MatrixXd reml_information(const std::vector<ShareBlock>& blocks, const Eigen::MatrixXd& Aw) {
  Eigen::MatrixXd I = Eigen::MatrixXd::Zero(kComponents, kComponents);
  const Eigen::Index m = Aw.rows();
  const Eigen::VectorXd cn = Aw.colwise().norm().transpose().cwiseMax(1e-300);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(Aw * cn.cwiseInverse().asDiagonal());
  qr.setThreshold(1e-10);
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(m, qr.rank());
  const Eigen::MatrixXd Pp = Eigen::MatrixXd::Identity(m, m) - Q * Q.transpose();
  std::vector<std::pair<int, Eigen::MatrixXd>> X;  // per component, its projected whitened share
  Eigen::Index at = 0;
  for (const ShareBlock& b : blocks) {
    for (size_t c = 0; c < 4; ++c) {
      if (b.W[c].size() == 0 || at + b.n > m) continue;
      auto it = std::find_if(X.begin(), X.end(), [&](const auto& x) { return x.first == b.comp[c]; });
      if (it == X.end()) {
        X.emplace_back(b.comp[c], Eigen::MatrixXd::Zero(m, m));
        it = X.end() - 1;
      }
      it->second.block(at, at, b.n, b.n) += b.W[c];
    }
    at += b.n;
  }
  if (at != m) return I;
  for (auto& x : X) x.second = Pp * x.second * Pp;
  for (const auto& [a, Xa] : X)
    for (const auto& [b, Xb] : X) I(a, b) += 0.5 * Xa.cwiseProduct(Xb).sum();
  return I;
}

// The effective degrees of freedom of a triad's covariance C (above): G the
// derivatives dC / dlog theta_a of the components it takes at their
// estimates, S the covariance of those components' log estimates.
void set_dof(TriadCalibration& t, const std::vector<Cov12>& G, const Eigen::MatrixXd& S) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  t.dof_bias.setConstant(kInf);
  t.dof_matrix.setConstant(kInf);
  t.dof = kInf;
  if (!t.covariance || G.empty()) return;
  const Cov12& C = *t.covariance;
  const auto n = static_cast<Eigen::Index>(G.size());
  const auto nu_of = [&](const Eigen::VectorXd& g, double var) {
    const double v = g.dot(S * g);
    return v > 0.0 ? 2.0 * var * var / v : kInf;
  };
  for (int i = 0; i < 12; ++i) {
    Eigen::VectorXd g(n);
    for (Eigen::Index a = 0; a < n; ++a) g[a] = G[static_cast<size_t>(a)](i, i);
    const double nu = nu_of(g, C(i, i));
    if (i < 3)
      t.dof_bias[i] = nu;
    else
      t.dof_matrix((i - 3) / 3, (i - 3) % 3) = nu;
  }
  const Eigen::LLT<Cov12> llt(C);
  if (llt.info() != Eigen::Success) return;
  std::vector<Cov12> H(G.size());
  Cov12 sum = Cov12::Zero();
  for (size_t a = 0; a < G.size(); ++a) {
    H[a] = llt.matrixL().solve(Cov12(llt.matrixL().solve(G[a]).transpose()));
    H[a] = 0.5 * (H[a] + H[a].transpose()).eval();
    sum += std::sqrt(std::max(0.0, S(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(a)))) * H[a];
  }
  const Eigen::SelfAdjointEigenSolver<Cov12> es(sum);
  if (es.info() != Eigen::Success) return;
  double mean = 0.0;  // E[e' C^-1 e]
  for (int m = 0; m < 12; ++m) {
    const Eigen::Matrix<double, 12, 1> u = es.eigenvectors().col(m);
    Eigen::VectorXd g(n);
    for (Eigen::Index a = 0; a < n; ++a) g[a] = u.dot(H[static_cast<size_t>(a)] * u);
    const double nu = nu_of(g, 1.0);
    mean += nu > 2.0 ? (std::isfinite(nu) ? nu / (nu - 2.0) : 1.0) : kInf;
  }
  t.dof = !std::isfinite(mean) ? 2.0 : mean > 12.0 * (1.0 + 1e-12) ? 2.0 * mean / (mean - 12.0) : kInf;
}

// dC / dlog theta_c by central differences (a factor e^0.1 each way).
template <class F>
std::optional<Cov12> log_derivative(const F& cov_at, Theta th, int c) {
  constexpr double h = 0.1;
  const double v = th[static_cast<size_t>(c)];
  th[static_cast<size_t>(c)] = v * std::exp(h);
  const std::optional<Cov12> up = cov_at(th);
  th[static_cast<size_t>(c)] = v * std::exp(-h);
  const std::optional<Cov12> down = cov_at(th);
  if (!up || !down) return std::nullopt;
  return Cov12((*up - *down) / (2.0 * h));
}

void set_rms(TriadCalibration& c) {
  double ss = 0.0;
  for (double v : c.residuals) ss += v * v;
  c.rms_residual = c.residuals.empty() ? 0.0 : std::sqrt(ss / static_cast<double>(c.residuals.size()));
}

Eigen::Matrix3d rot(const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

// The first position's attitude from its up axis and the heading of its
// reference axis (x, or y when x is vertical): C_n_b = N B^T with matching
// triads in body and NED.
Eigen::Matrix3d first_attitude(const Eigen::Vector3d& up_b, double heading_rad) {
  const Eigen::Vector3d ref_b = std::abs(up_b.x()) > 0.5 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d up_n(0, 0, -1), ref_n(std::cos(heading_rad), std::sin(heading_rad), 0);
  Eigen::Matrix3d B, N;
  B << ref_b, up_b, ref_b.cross(up_b);
  N << ref_n, up_n, ref_n.cross(up_n);
  return N * B.transpose();
}

// What one labelled segment gives.
struct SegData {
  const PositionSegment* seg = nullptr;
  size_t b0 = 0;  // first sample of the integration (turns: (t[b0-1], t[end-1]])
  double T_s = 0.0;
  double t_mid_s = 0.0;                                 // the middle of the segment's span
  TriadMean accel, gyro;                                // static
  Eigen::Vector3d theta_raw = Eigen::Vector3d::Zero();  // turn: integrated raw gyro
  double turn_rad = 0.0, sigma_turn_rad = 0.0;          // turn: angle used and its sigma
  std::vector<double> profile_rad;                      // turn: angle turned at each sample
  int chain = -1;                                       // its orientation chain (-1: none)
  Eigen::Matrix3d C0 = Eigen::Matrix3d::Identity();     // C_n_b at the start, for its chain at heading 0
  // Earth rate in body axes (static) or integrated over the turn = E Rz(psi)^T omega_ie_n,
  // psi the chain's heading: E = C0^T (static), sum of R^T dt C0^T (turn).
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d R_int = Eigen::Matrix3d::Zero();      // turn: sum of R^T dt (body(now) <- body(start))
  Eigen::Vector3d up_before = Eigen::Vector3d::Zero();  // turn: up axis before it (0: unknown)
};

// Rz(psi)^T omega_ie_n (NED, a heading psi about down) and its derivative.
Eigen::Vector3d earth_at_heading(double psi, double Om, double sinL, double cosL) {
  return {Om * cosL * std::cos(psi), -Om * cosL * std::sin(psi), -Om * sinL};
}
Eigen::Vector3d d_earth_at_heading(double psi, double Om, double cosL) {
  return {-Om * cosL * std::sin(psi), -Om * cosL * std::cos(psi), 0.0};
}

}  // namespace

bool PositionsOptions::IsValid(std::string* why) const {
  if (!(g_mps2 > 9.0 && g_mps2 < 10.5)) {
    if (why) *why = "gravity must be about 9.8 m/s^2";
    return false;
  }
  if (heading_rad && !std::isfinite(*heading_rad)) {
    if (why) *why = "the heading must be finite";
    return false;
  }
  if (!(label_turn_sigma_rad > 0.0) || !(encoder_sigma_rad > 0.0)) {
    if (why) *why = "the turn-angle sigmas must be positive";
    return false;
  }
  return true;
}

Result<PositionsResult> multipos_known_orientations(std::span<const ImuSample> s, std::span<const PositionSegment> segs,
                                                    const PositionsOptions& o, std::span<const double> table_deg) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  PositionsResult out;
  const double g = o.g_mps2;
  const double Om = earth::kRate_radps;
  const bool have_lat = o.lat_rad.has_value();
  const double sinL = have_lat ? std::sin(*o.lat_rad) : 0.0, cosL = have_lat ? std::cos(*o.lat_rad) : 0.0;
  const Eigen::Vector3d omega_ie_n(Om * cosL, 0.0, -Om * sinL);  // NED
  if (!have_lat) out.notes.push_back("no latitude: the earth rate is not removed; it widens the gyro sigmas instead");
  const bool encoder = !table_deg.empty() && table_deg.size() == s.size();

  // Pass 1: what each segment gives.
  std::vector<SegData> data;
  for (const PositionSegment& seg : segs) {
    if (seg.end <= seg.begin + 1 || seg.end > s.size()) continue;
    SegData d;
    d.seg = &seg;
    if (seg.kind == PositionSegment::Kind::kStatic) {
      const auto span = s.subspan(seg.begin, seg.end - seg.begin);
      d.accel = triad_mean(span, false);
      d.gyro = triad_mean(span, true);
      d.T_s = s[seg.end - 1].t_s - s[seg.begin].t_s;
      d.T_s *= static_cast<double>(span.size()) / static_cast<double>(span.size() - 1);  // n samples cover n dt
      d.t_mid_s = s[seg.end - 1].t_s - 0.5 * d.T_s;
    } else {
      d.b0 = std::max<size_t>(seg.begin, 1);
      d.T_s = s[seg.end - 1].t_s - s[d.b0 - 1].t_s;
      d.t_mid_s = s[seg.end - 1].t_s - 0.5 * d.T_s;
      std::vector<double> cum;
      double along = 0.0;
      for (size_t k = d.b0; k < seg.end; ++k) {
        const Eigen::Vector3d inc = s[k].omega_b_radps * (s[k].t_s - s[k - 1].t_s);
        d.theta_raw += inc;
        along += inc.dot(seg.turn_axis_b);
        cum.push_back(along);
      }
      d.turn_rad = seg.turn_rad;
      d.sigma_turn_rad = o.label_turn_sigma_rad;
      if (encoder && std::isfinite(table_deg[d.b0 - 1]) && std::isfinite(table_deg[seg.end - 1])) {
        // Unwrapped: the sum of the sample-to-sample changes, each within +-180 deg.
        std::vector<double> enc;
        double turned_deg = 0.0;
        bool finite = true;
        for (size_t k = d.b0; k < seg.end; ++k) {
          const double step = std::remainder(table_deg[k] - table_deg[k - 1], 360.0);
          finite = finite && std::isfinite(step);
          turned_deg += step;
          enc.push_back(turned_deg);
        }
        const double turned = units::deg_to_rad(std::abs(turned_deg));
        if (finite) {
          if (std::abs(turned - std::abs(seg.turn_rad)) >
              std::max(units::deg_to_rad(5.0), 0.05 * std::abs(seg.turn_rad))) {
            return Error::bad_input("turn \"" + seg.label + "\" at t = " + std::to_string(s[seg.begin].t_s) +
                                    " s: the table's encoder turned " + std::to_string(std::abs(turned_deg)) +
                                    " deg, the label says " +
                                    std::to_string(std::abs(units::rad_to_deg(seg.turn_rad))));
          }
          d.turn_rad = std::copysign(turned, seg.turn_rad);
          d.sigma_turn_rad = std::sqrt(2.0) * o.encoder_sigma_rad;
          const double sign = turned_deg * seg.turn_rad < 0.0 ? -1.0 : 1.0;  // table axis against the body axis
          for (double e : enc) d.profile_rad.push_back(sign * units::deg_to_rad(e));
          ++out.turns_from_encoder;
        }
      }
      if (d.profile_rad.empty()) {
        // The gyro's own profile, scaled to the turn angle (only its shape matters).
        for (double c : cum) d.profile_rad.push_back(std::abs(along) > 0.0 ? d.turn_rad * c / along : 0.0);
      }
    }
    data.push_back(std::move(d));
  }

  // The bias drift column, about the record's middle, when the positions
  // can spare a parameter (10 or more): a drift over the record would
  // otherwise pass into the scale factors of positions far apart in time.
  // t_ref: the static positions' duration-weighted mean time, where the
  // trend's value is the drift's mean over them.
  const double t0_s = s.front().t_s;
  size_t statics = 0;
  double t_ref = 0.0, t_static = 0.0;
  for (const SegData& d : data) {
    if (d.seg->kind != PositionSegment::Kind::kStatic) continue;
    ++statics;
    t_ref += d.T_s * d.t_mid_s;
    t_static += d.T_s;
  }
  t_ref = t_static > 0.0 ? t_ref / t_static : 0.5 * (s.front().t_s + s.back().t_s);
  const int np = statics >= 10 ? 5 : 4;
  // The positions' scatter (about the trend, when fitted) is the drift's
  // random walk, shared by neighbours in time, not independent: also on the
  // six-position record (8 positions, no trend), where treating them as
  // independent made the accelerometer biases' sigmas twice their errors
  // and the scale factors' 0.75 of theirs.
  const bool drift_walk = statics >= 6;
  const auto set_walk = [&](Row& r, const SegData& d, double wz) {
    if (!drift_walk) return;
    r.w0_s = d.t_mid_s - 0.5 * d.T_s - t0_s;
    r.w1_s = d.t_mid_s + 0.5 * d.T_s - t0_s;
    r.wz = wz;
  };
  out.drift_fitted = np == 5;
  if (np == 4)
    out.notes.push_back("bias drift not fitted: fewer than 10 positions (its scatter widens the sigmas instead)");
  if (drift_walk) {
    out.notes.push_back(
        "accelerometer extra scatter not estimated: the bias's random walk (accel_drift_walk) takes the static "
        "means' scatter");
  }

  // The gyro's raw units per rad/s and its rough bias, for the gap test.
  std::vector<double> scales;
  Eigen::Vector3d b_rough = Eigen::Vector3d::Zero();
  size_t n_static = 0;
  for (const SegData& d : data) {
    if (d.seg->kind == PositionSegment::Kind::kTurn) {
      scales.push_back(std::abs(d.theta_raw.dot(d.seg->turn_axis_b) / d.turn_rad));
    } else {
      b_rough += d.gyro.mean;
      ++n_static;
    }
  }
  if (n_static) b_rough /= static_cast<double>(n_static);
  double raw_per_radps = 1.0;
  if (!scales.empty()) {
    std::nth_element(scales.begin(), scales.begin() + static_cast<std::ptrdiff_t>(scales.size() / 2), scales.end());
    raw_per_radps = scales[scales.size() / 2];
  }

  // The orientation chains: from a static position, through the labelled
  // turns (their measured angles), to an unlabelled gap in which the gyro
  // turns more than 0.5 deg or a static label that disagrees (a remount).
  // Each chain's attitude is kept for heading 0: a heading psi turns every
  // attitude of the chain by Rz(psi) about down.
  struct Chain {
    ChainHeading h;
    bool unknown = false;  // its heading is estimated from the data
    double psi = 0.0;
  };
  std::vector<Chain> chains;
  if (have_lat) {
    std::optional<Eigen::Matrix3d> C;
    size_t prev_end = 0;
    bool broke = false;
    for (SegData& d : data) {
      if (C) {
        Eigen::Vector3d gap = Eigen::Vector3d::Zero();
        for (size_t k = std::max<size_t>(prev_end, 1); k < d.seg->begin; ++k)
          gap += (s[k].omega_b_radps - b_rough) * (s[k].t_s - s[k - 1].t_s);
        if (gap.norm() / raw_per_radps > units::deg_to_rad(0.5)) C.reset(), broke = true;
      }
      if (d.seg->kind == PositionSegment::Kind::kStatic) {
        if (C && (C->transpose() * Eigen::Vector3d(0, 0, -1)).dot(d.seg->up_b) < std::cos(units::deg_to_rad(5.0)))
          C.reset(), broke = true;
        if (!C) {
          C = first_attitude(d.seg->up_b, 0.0);
          Chain ch;
          ch.h.first_label = d.seg->label;
          ch.h.t_begin_s = s[d.seg->begin].t_s;
          if (chains.empty() && o.heading_rad) {
            ch.psi = *o.heading_rad;
            ch.h.heading_rad = *o.heading_rad;
          } else {
            ch.unknown = true;
            ch.h.source = ChainHeading::Source::kEstimated;
          }
          chains.push_back(ch);
        }
        d.chain = static_cast<int>(chains.size()) - 1;
        d.C0 = *C;
        d.E = C->transpose();
      } else if (C) {
        d.chain = static_cast<int>(chains.size()) - 1;
        d.C0 = *C;
        C = *C * rot(d.seg->turn_axis_b, d.turn_rad);
      }
      if (d.chain >= 0) ++chains.back().h.segments;
      prev_end = d.seg->end;
    }
    if (broke && o.heading_rad) {
      out.notes.push_back(
          "the orientation chain from the heading broke (an unlabelled motion or a label that disagrees): "
          "the later chains' headings are estimated from the data");
    }
    if (!o.heading_rad) {
      out.notes.push_back(
          "no heading: each orientation chain's heading is estimated with the gyro calibration (a multi-position "
          "gyrocompass), its uncertainty carried into every gyro sigma");
    }
  }
  {
    Eigen::Vector3d last_up = Eigen::Vector3d::Zero();
    for (SegData& d : data) {
      if (d.seg->kind == PositionSegment::Kind::kStatic) {
        last_up = d.seg->up_b;
      } else {
        d.up_before = last_up;
        if (last_up.norm() > 0.5) last_up = rot(d.seg->turn_axis_b, d.turn_rad).transpose() * last_up;
      }
    }
  }
  // Accelerometers: y_k = K_k . (g up_b) + b_k per static mean.
  std::array<std::vector<Row>, 3> arows;
  std::map<std::string, std::vector<Eigen::Vector3d>> by_face;  // for the six-position closed form
  size_t n_acc = 0;
  for (const SegData& d : data) {
    if (d.seg->kind != PositionSegment::Kind::kStatic) continue;
    ++n_acc;
    by_face[d.seg->label.substr(0, 2)].push_back(d.accel.mean);
    for (int k = 0; k < 3; ++k) {
      Row r;
      r.a << g * d.seg->up_b, 1.0, d.t_mid_s - t_ref;
      r.y = d.accel.mean[k];
      r.var = std::max(1e-300, d.accel.sigma_mean[k] * d.accel.sigma_mean[k]);
      // A misfit eps of the mounting tilts up to up + up x eps: row k moves by g (e_k x up) . eps.
      r.mount = d.chain;
      r.j = g * Eigen::Vector3d::Unit(k).cross(d.seg->up_b);
      set_walk(r, d, 1.0);
      arows[static_cast<size_t>(k)].push_back(r);
    }
  }
  if (n_acc < 5) {
    return Error::bad_input("too few labelled static positions: found " + std::to_string(n_acc) +
                            ", need at least 6 (each axis up and down: +x -x +y -y +z -z)");
  }
  // The mountings' misfit (two or more of them: a fixture's faces, each a
  // little off its label): the accelerometers see it at g eps, far above
  // their noise. Its variance tau2 (per axis, isotropic) maximises the
  // three rows' restricted likelihood (REML; each row's own extra variance
  // found for it by Paule-Mandel at each tau2), which tells the scatter
  // shared within a mounting from the scatter of each position. The gyros'
  // turns see the same eps (a turn axis tilted by it) and take this tau2.
  // With the drift's random walk, each row's rate q is found by REML with
  // tau2 held and tau2 with the rates held, twice (without it, each row's
  // extra variance is found at each tau2).
  Mounting mount;
  std::array<double, 3> a_walk{};
  const auto accel_reml_at = [&](double t2) {
    double l = 0.0;
    for (size_t k = 0; k < 3; ++k) {
      const RowFit f = drift_walk ? solve_weighted(arows[k], Extra{0.0, 0.0}, np, false, Mounting{t2, a_walk[k]})
                                  : fit_row(arows[k], np, 0.0, Mounting{t2, 0.0});
      if (!f.ok) return -std::numeric_limits<double>::infinity();
      l += f.reml;
    }
    return l;
  };
  // The tau2 that maximises a restricted likelihood: sigma from 0.01 arcsec
  // to 3 deg (a factor 3.5 a step), or 0.
  const auto search_tau2 = [](const auto& reml_at) {
    const double x = argmax_log([&](double lx) { return reml_at(std::isfinite(lx) ? std::exp(2.0 * lx) : 0.0); },
                                std::log(units::deg_to_rad(0.01 / 3600.0)), std::log(units::deg_to_rad(3.0)), 11);
    return std::isfinite(x) ? std::exp(2.0 * x) : 0.0;
  };
  const auto accel_walks = [&]() {
    if (drift_walk)
      for (size_t k = 0; k < 3; ++k) a_walk[k] = reml_drift_rate(arows[k], Extra{0.0, 0.0}, np, mount);
  };
  accel_walks();
  if (chains.size() >= 2) {
    for (int round = 0; round < (drift_walk ? 2 : 1); ++round) {
      mount.tau2 = search_tau2(accel_reml_at);
      accel_walks();
    }
  }
  std::array<RowFit, 3> accel_fits;
  const auto fit_accel = [&]() {
    std::array<RowFit, 3>& fa = accel_fits;
    bool ok = true;
    for (size_t k = 0; k < 3; ++k) {
      fa[k] = fit_row(arows[k], np, 0.0, mount, drift_walk, drift_walk);
      if (drift_walk && fa[k].ok)
        fa[k].cov = drift_predictive_cov(arows[k], fa[k].extra, np, Mounting{mount.tau2, fa[k].q}, fa[k].p, fa[k].cov);
      ok = ok && fa[k].ok;
      // Integrated over the drift's rate, the static means' scatter is the
      // walk's: no extra sigma is estimated apart from it (NaN, not 0).
      out.accel_extra_sigma_mps2[static_cast<Eigen::Index>(k)] =
          drift_walk ? std::numeric_limits<double>::quiet_NaN() : std::sqrt(fa[k].extra[0]);
      out.accel_drift_walk_mps2psqrts[static_cast<Eigen::Index>(k)] = std::sqrt(fa[k].q);
      if (np == 5 && fa[k].ok) out.accel_drift_mps3[static_cast<Eigen::Index>(k)] = fa[k].p[4];
    }
    out.accel = TriadCalibration{};
    if (!ok || !calibration_from_rows(fa, out.accel)) return false;
    for (const SegData& d : data) {
      if (d.seg->kind != PositionSegment::Kind::kStatic) continue;
      const Eigen::Vector3d r = out.accel.apply(d.accel.mean) - g * d.seg->up_b;
      for (int k = 0; k < 3; ++k) out.accel.residuals.push_back(r[k]);
    }
    set_rms(out.accel);
    out.mounting_misfit_sigma_rad = std::sqrt(mount.tau2);
    return true;
  };
  if (!fit_accel()) {
    return Error::bad_input(
        "the labelled positions do not determine the accelerometer calibration: record each axis "
        "up and down (+x -x +y -y +z -z)");
  }
  // What the gyros take (each row finds its own drift); the gyro turns see
  // the misfit too (a turn axis tilted by it), and tau2 is found again from
  // both triads once the gyros' matrix is known.
  Mounting misfit_only{mount.tau2, 0.0};

  // The classic six-position closed form, as a cross-check.
  bool six = true;
  for (const char* f : {"+x", "-x", "+y", "-y", "+z", "-z"}) six = six && by_face.count(f);
  if (six) {
    const auto mean_of = [&](const char* f) {
      Eigen::Vector3d m = Eigen::Vector3d::Zero();
      for (const auto& v : by_face[f]) m += v;
      return Eigen::Vector3d(m / static_cast<double>(by_face[f].size()));
    };
    Eigen::Matrix3d K;
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    const char* up_faces[3] = {"+x", "+y", "+z"};
    const char* down_faces[3] = {"-x", "-y", "-z"};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d yu = mean_of(up_faces[k]), yd = mean_of(down_faces[k]);
      K.col(k) = (yu - yd) / (2.0 * g);
      b += (yu + yd) / 6.0;
    }
    TriadCalibration c6;
    c6.matrix = K.inverse();
    c6.bias = b;
    c6.fitted = true;
    out.accel_six_position = c6;
  } else {
    out.notes.push_back("six-position closed form skipped: not every face (+x -x +y -y +z -z) is labelled");
  }

  // Gyro white noise per axis from the static means: sigma_mean^2 T = N^2.
  Eigen::Vector3d N2 = Eigen::Vector3d::Zero();
  for (const SegData& d : data) {
    if (d.seg->kind == PositionSegment::Kind::kStatic) N2 += (d.gyro.sigma_mean.array().square() * d.T_s).matrix();
  }
  if (n_static) N2 /= static_cast<double>(n_static);
  out.gyro_arw_radpsqrts = N2.cwiseSqrt() / raw_per_radps;

  // Per turn: the integrated rotation R_int = sum of R^T dt (body(now) <-
  // body(start), mid-sample), which maps a constant start-frame rate to the
  // integrated body one: with the chain, E = R_int C0^T; without it the
  // vertical part along up and the variance of the horizontal part for a
  // heading at random, (Omega cos L)^2 / 2 (u1 u1^T + u2 u2^T), u1 and u2
  // the integrated horizontal directions h1, h2 of the start.
  std::vector<Eigen::Vector3d> earth_vert(data.size(), Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> earth_var(data.size(), Eigen::Vector3d::Zero());
  for (size_t i = 0; i < data.size(); ++i) {
    SegData& d = data[i];
    if (d.seg->kind != PositionSegment::Kind::kTurn) continue;
    double prev = 0.0;
    for (size_t k = d.b0; k < d.seg->end; ++k) {
      const double phi = d.profile_rad[k - d.b0];
      d.R_int += rot(d.seg->turn_axis_b, 0.5 * (phi + prev)).transpose() * (s[k].t_s - s[k - 1].t_s);
      prev = phi;
    }
    if (d.chain >= 0) d.E = d.R_int * d.C0.transpose();
    if (have_lat && d.up_before.norm() > 0.5) {
      const Eigen::Vector3d h1 = d.up_before.unitOrthogonal(), h2 = d.up_before.cross(h1);
      earth_vert[i] = d.R_int * (Om * sinL * d.up_before);
      earth_var[i] = Om * Om * cosL * cosL / 2.0 * ((d.R_int * h1).cwiseAbs2() + (d.R_int * h2).cwiseAbs2());
    } else {  // nothing known: a direction at random, Omega^2 T^2 / 3 per axis (a bound)
      earth_var[i].setConstant(Om * Om * d.T_s * d.T_s / 3.0);
    }
  }
  // Whether segment i's orientation is used: in a chain whose heading is
  // given or estimable.
  const auto oriented = [&](const SegData& d) {
    return d.chain >= 0 && chains[static_cast<size_t>(d.chain)].h.source != ChainHeading::Source::kUndetermined;
  };
  // A turn's true integrated angle in body axes at the chains' headings
  // (unoriented: the vertical earth rate only).
  const auto theta_true_at = [&](size_t i) -> Eigen::Vector3d {
    const SegData& d = data[i];
    const Eigen::Vector3d phi = d.turn_rad * d.seg->turn_axis_b;
    if (!oriented(d)) return phi + earth_vert[i];
    return phi + d.E * earth_at_heading(chains[static_cast<size_t>(d.chain)].psi, Om, sinL, cosL);
  };

  // Gyros: per row k, static means (rad/s) and turns (rad), each weighted by
  // its own noise; K weights the turn angle's error and the misalignments'
  // view of an unknown horizontal earth rate.
  const auto gyro_rows = [&](int k, const Eigen::Matrix3d& K) {
    std::vector<Row> rows;
    for (size_t i = 0; i < data.size(); ++i) {
      const SegData& d = data[i];
      Row r;
      const bool known = oriented(d);
      const double psi = known ? chains[static_cast<size_t>(d.chain)].psi : 0.0;
      if (known && chains[static_cast<size_t>(d.chain)].unknown) {
        r.chain = d.chain;
        r.d = d.E * d_earth_at_heading(psi, Om, cosL);
      }
      if (d.seg->kind == PositionSegment::Kind::kStatic) {
        r.y = d.gyro.mean[k];
        r.var = d.gyro.sigma_mean[k] * d.gyro.sigma_mean[k];
        if (known) {
          r.a << d.E * earth_at_heading(psi, Om, sinL, cosL), 1.0, d.t_mid_s - t_ref;
        } else if (have_lat) {
          if (std::abs(d.seg->up_b[k]) < 0.5) continue;  // a horizontal axis: its earth rate is unknown
          r.a << Om * sinL * d.seg->up_b, 1.0, d.t_mid_s - t_ref;
          // The misalignments see the unknown horizontal earth rate.
          double off2 = 0.0;
          for (int j = 0; j < 3; ++j) off2 += j == k ? 0.0 : K(k, j) * K(k, j);
          r.var += off2 * Om * Om * cosL * cosL / 2.0;
        } else {
          r.a << 0.0, 0.0, 0.0, 1.0, d.t_mid_s - t_ref;
          r.var += K.row(k).squaredNorm() * Om * Om / 3.0;
        }
        r.extra_coef = 1.0;
        set_walk(r, d, 1.0);
      } else {
        r.y = d.theta_raw[k];
        r.a << theta_true_at(i), d.T_s, d.T_s * (d.t_mid_s - t_ref);
        const double Kax = K.row(k).dot(d.seg->turn_axis_b);
        r.var = N2[k] * d.T_s + Kax * Kax * d.sigma_turn_rad * d.sigma_turn_rad;
        if (!known)
          for (int j = 0; j < 3; ++j) r.var += K(k, j) * K(k, j) * earth_var[i][j];
        r.extra_coef = 1.0;
        r.group = 1;
        // The mounting's misfit eps tilts the turn axis to axis + axis x eps:
        // row k moves by turn K_k . (axis x eps) = turn (K_k' x axis) . eps.
        // (A static mean moves by K_k . (omega_b x eps): Omega eps, far below its noise.)
        r.mount = d.chain;
        r.j = d.turn_rad * Eigen::Vector3d(K.row(k).transpose()).cross(d.seg->turn_axis_b);
        set_walk(r, d, d.T_s);  // the drift integrated over the turn
      }
      r.var = std::max(r.var, 1e-300);
      rows.push_back(r);
    }
    return rows;
  };

  // The gyros' share of the covariance's degrees of freedom (gyro_uncertainty below).
  Eigen::MatrixXd gyro_info = Eigen::MatrixXd::Zero(kComponents, kComponents);
  Theta gyro_theta{};
  std::vector<std::pair<int, Cov12>> gyro_G;
  size_t turns = 0;
  for (const SegData& d : data) turns += d.seg->kind == PositionSegment::Kind::kTurn;
  if (turns < 3) {
    out.notes.push_back("gyro not fitted: label turns about x, y and z (rot:AXIS:ANGLE_DEG) for the gyro matrix");
    for (Chain& ch : chains) {
      if (!ch.unknown) continue;
      ch.h.source = ChainHeading::Source::kUndetermined;
      ch.h.why = "the gyro is not fitted (no turns labelled)";
    }
  } else {
    std::array<RowFit, 3> fg;
    std::optional<Eigen::MatrixXd> joint_cov;
    bool ok = true;
    // Headings to estimate; one whose sigma comes out above 15 deg is beyond
    // the linearisation: that chain falls back to the vertical earth rate
    // (its horizontal part a variance) and the fit runs again.
    for (size_t attempt = 0; attempt <= chains.size(); ++attempt) {
      std::vector<size_t> est;
      for (size_t c = 0; c < chains.size(); ++c)
        if (chains[c].unknown && chains[c].h.source == ChainHeading::Source::kEstimated) est.push_back(c);
      const auto nu = static_cast<Eigen::Index>(est.size());
      const double shared = static_cast<double>(nu) / 3.0;
      Eigen::Matrix3d K = raw_per_radps * Eigen::Matrix3d::Identity();
      std::array<Extra, 3> extra{};
      std::array<double, 3> walk{};  // each row's drift rate q
      // Each estimated heading starts at the best of a 15 deg grid (the
      // others held), the rows fitted with the noise weights alone.
      for (const size_t c : est) {
        double best = std::numeric_limits<double>::infinity(), best_psi = 0.0;
        for (int step = 0; step < 24; ++step) {
          chains[c].psi = units::deg_to_rad(15.0 * step);
          double chi2 = 0.0;
          for (int k = 0; k < 3; ++k) {
            const RowFit f = solve_weighted(gyro_rows(k, K), Extra{0.0, 0.0}, np, false, misfit_only);
            chi2 += f.ok ? f.chi2 : std::numeric_limits<double>::infinity();
          }
          if (chi2 < best) best = chi2, best_psi = chains[c].psi;
        }
        chains[c].psi = best_psi;
      }
      // The three rows and the headings as one system, linearised at the
      // rows' parameters and the headings, whitened by the weights (K, the
      // misfit t2, each row's rate wk and extra variances ex): the design A
      // (the rows' parameters, then the headings) and the residuals r.
      const auto joint_system = [&](double t2, const std::array<double, 3>& wk, const std::array<Extra, 3>& ex,
                                    Eigen::MatrixXd& A, Eigen::VectorXd& r) -> bool {
        const Eigen::Index n = 3 * np + nu;
        std::array<std::vector<Row>, 3> rows;
        Eigen::Index m = 0;
        for (int k = 0; k < 3; ++k) {
          rows[static_cast<size_t>(k)] = gyro_rows(k, K);
          m += static_cast<Eigen::Index>(rows[static_cast<size_t>(k)].size());
        }
        if (m <= n) return false;
        A = Eigen::MatrixXd::Zero(m, n);
        r.resize(m);
        Eigen::Index i = 0;
        for (int k = 0; k < 3; ++k) {
          const Eigen::VectorXd& p = fg[static_cast<size_t>(k)].p;
          const std::vector<Row>& rk = rows[static_cast<size_t>(k)];
          // [this row's parameters, the headings, the residual], whitened together.
          Eigen::MatrixXd M = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rk.size()), np + nu + 1);
          for (size_t q = 0; q < rk.size(); ++q) {
            const Row& row = rk[q];
            const auto iq = static_cast<Eigen::Index>(q);
            M.block(iq, 0, 1, np) = row.a.head(np).transpose();
            for (Eigen::Index u = 0; u < nu; ++u)
              if (row.chain == static_cast<int>(est[static_cast<size_t>(u)])) M(iq, np + u) = row.d.dot(p.head<3>());
            M(iq, np + nu) = row.y - row.a.head(np).dot(p);
          }
          const Mounting mk_shared{t2, wk[static_cast<size_t>(k)]};
          if (!std::isfinite(whiten(rk, ex[static_cast<size_t>(k)], mk_shared, M))) return false;
          const auto mk = static_cast<Eigen::Index>(rk.size());
          A.block(i, k * np, mk, np) = M.leftCols(np);
          A.block(i, 3 * np, mk, nu) = M.middleCols(np, nu);
          r.segment(i, mk) = M.col(np + nu);
          i += mk;
        }
        return true;
      };
      // Gauss-Newton on the three rows and the headings together, the
      // weights fixed (K, extra): the covariance of the joint solution
      // carries each heading's uncertainty into every gyro parameter.
      const auto joint = [&]() -> bool {
        const Eigen::Index n = 3 * np + nu;
        for (int it = 0; it < 30; ++it) {
          Eigen::MatrixXd A;
          Eigen::VectorXd r;
          if (!joint_system(misfit_only.tau2, walk, extra, A, r)) return false;
          const Eigen::VectorXd cn = A.colwise().norm().transpose().cwiseMax(1e-300);
          const Eigen::MatrixXd As = A * cn.cwiseInverse().asDiagonal();
          Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(As);
          qr.setThreshold(1e-10);
          if (qr.rank() < n) return false;
          const Eigen::VectorXd delta = qr.solve(r).cwiseQuotient(cn);
          if (!delta.allFinite()) return false;
          for (int k = 0; k < 3; ++k) fg[static_cast<size_t>(k)].p += delta.segment(k * np, np);
          double step = 0.0;
          for (Eigen::Index u = 0; u < nu; ++u) {
            chains[est[static_cast<size_t>(u)]].psi += delta[3 * np + u];
            step = std::max(step, std::abs(delta[3 * np + u]));
          }
          if (step < 1e-9 || it == 29) {
            joint_cov =
                cn.cwiseInverse().asDiagonal() * (As.transpose() * As).inverse() * cn.cwiseInverse().asDiagonal();
            return joint_cov->allFinite();
          }
        }
        return false;
      };
      // What the gyros give the covariance's degrees of freedom (set_dof):
      // their rows' REML information on the components (each row's, and
      // the misfit's), and dC / dlog theta of the gyro covariance for each
      // component it takes at its estimate (the drift rate not where it is
      // integrated over: rows fitted alone).
      const auto gyro_uncertainty = [&]() {
        Theta th{};
        th[0] = misfit_only.tau2;
        std::vector<ShareBlock> blocks;
        Eigen::Index m = 0;
        std::vector<Eigen::MatrixXd> designs;
        for (int k = 0; k < 3; ++k) {
          const auto ku = static_cast<size_t>(k);
          th[static_cast<size_t>(comp_q(true, k))] = walk[ku];
          for (int gr = 0; gr < 2; ++gr)
            th[static_cast<size_t>(comp_extra(true, k, gr))] = extra[ku][static_cast<size_t>(gr)];
          const std::vector<Row> rows = gyro_rows(k, K);
          const Mounting mt{misfit_only.tau2, walk[ku]};
          blocks.push_back({whitened_shares(rows, extra[ku], mt),
                            {0, comp_q(true, k), comp_extra(true, k, 0), comp_extra(true, k, 1)},
                            static_cast<Eigen::Index>(rows.size())});
          // The turns see the misfit through the accelerometers' own
          // functionals (row k: K_k x axis, the axis the face's up, against
          // g e_k x up): they measure the same few combinations of the
          // faces' eps again, not new draws of it, so that adding their
          // information on tau2 to the accelerometers' would count it twice
          // (the fixture's misalignments then came out at 12 degrees of
          // freedom, a mean z^2 of 1.20; seen over five draws: 1.47, and
          // 1.51 with 6).
          blocks.back().W[0].resize(0, 0);
          if (nu == 0) designs.push_back(whitened_design(rows, extra[ku], mt, np));
          m += static_cast<Eigen::Index>(rows.size());
        }
        Eigen::MatrixXd Aw;
        if (nu > 0) {
          Eigen::VectorXd r;
          if (!joint_system(misfit_only.tau2, walk, extra, Aw, r)) return;
        } else {
          Aw = Eigen::MatrixXd::Zero(m, 3 * np);
          Eigen::Index i = 0;
          for (int k = 0; k < 3; ++k) {
            const Eigen::MatrixXd& d = designs[static_cast<size_t>(k)];
            if (d.rows() == 0) return;
            Aw.block(i, k * np, d.rows(), np) = d;
            i += d.rows();
          }
        }
        gyro_info = reml_information(blocks, Aw);
        const auto cov_at = [&](const Theta& t) -> std::optional<Cov12> {
          std::array<double, 3> wk{};
          std::array<Extra, 3> ex{};
          for (int k = 0; k < 3; ++k) {
            wk[static_cast<size_t>(k)] = t[static_cast<size_t>(comp_q(true, k))];
            for (int gr = 0; gr < 2; ++gr)
              ex[static_cast<size_t>(k)][static_cast<size_t>(gr)] = t[static_cast<size_t>(comp_extra(true, k, gr))];
          }
          std::array<RowFit, 3> fits = fg;
          std::optional<Eigen::MatrixXd> jc;
          if (nu == 0) {
            for (int k = 0; k < 3; ++k) {
              const auto ku = static_cast<size_t>(k);
              const std::vector<Row> rows = gyro_rows(k, K);
              const Mounting mt{t[0], wk[ku]};
              RowFit f = solve_weighted(rows, ex[ku], np, false, mt);
              if (!f.ok) return std::nullopt;
              fits[ku].cov = drift_walk ? drift_predictive_cov(rows, ex[ku], np, mt, fits[ku].p, f.cov) : f.cov;
            }
          } else {
            Eigen::MatrixXd A;
            Eigen::VectorXd r;
            if (!joint_system(t[0], wk, ex, A, r)) return std::nullopt;
            const Eigen::VectorXd cn = A.colwise().norm().transpose().cwiseMax(1e-300);
            const Eigen::MatrixXd As = A * cn.cwiseInverse().asDiagonal();
            jc = cn.cwiseInverse().asDiagonal() * (As.transpose() * As).inverse() * cn.cwiseInverse().asDiagonal();
          }
          TriadCalibration c;
          if (!calibration_from_rows(fits, c, jc ? &*jc : nullptr, np) || !c.covariance->allFinite())
            return std::nullopt;
          return c.covariance;
        };
        std::vector<int> comps = {0};
        for (int k = 0; k < 3; ++k) {
          if (nu > 0 || !drift_walk) comps.push_back(comp_q(true, k));
          comps.push_back(comp_extra(true, k, 0));
          comps.push_back(comp_extra(true, k, 1));
        }
        gyro_theta = th;
        gyro_G.clear();
        for (const int c : comps) {
          if (!(th[static_cast<size_t>(c)] > 0.0)) continue;
          const std::optional<Cov12> G = log_derivative(cov_at, th, c);
          if (G && G->allFinite()) gyro_G.emplace_back(c, *G);
        }
      };
      ok = true;
      joint_cov.reset();
      for (int pass = 0; pass < 2 && ok; ++pass) {
        for (int k = 0; k < 3 && ok; ++k) {
          fg[static_cast<size_t>(k)] =
              fit_row(gyro_rows(k, K), np, shared, misfit_only, drift_walk, drift_walk && nu == 0);
          ok = fg[static_cast<size_t>(k)].ok;
          if (ok) extra[static_cast<size_t>(k)] = fg[static_cast<size_t>(k)].extra;
          if (ok) walk[static_cast<size_t>(k)] = fg[static_cast<size_t>(k)].q;
        }
        if (ok && nu > 0) ok = joint();
        if (ok && pass == 0) {
          for (int k = 0; k < 3; ++k) K.row(k) = fg[static_cast<size_t>(k)].p.head<3>().transpose();
          if (chains.size() >= 2) {
            // The misfit from both triads: the accelerometers see g eps, the
            // turns turn eps (their noise far below it), the rest held.
            misfit_only.tau2 = search_tau2([&](double t2) {
              double l = accel_reml_at(t2);
              for (int k = 0; k < 3; ++k) {
                const RowFit f = solve_weighted(gyro_rows(k, K), extra[static_cast<size_t>(k)], np, false,
                                                Mounting{t2, walk[static_cast<size_t>(k)]});
                l += f.ok ? f.reml : -std::numeric_limits<double>::infinity();
              }
              return l;
            });
          }
        }
      }
      if (nu == 0) {
        // Each row alone: its covariance over its drift rate's posterior.
        for (int k = 0; k < 3 && ok && drift_walk; ++k) {
          RowFit& f = fg[static_cast<size_t>(k)];
          f.cov = drift_predictive_cov(gyro_rows(k, K), f.extra, np, Mounting{misfit_only.tau2, f.q}, f.p, f.cov);
        }
        if (ok) gyro_uncertainty();
        break;
      }
      bool again = false;
      for (Eigen::Index u = 0; u < nu; ++u) {
        Chain& ch = chains[est[static_cast<size_t>(u)]];
        const double sd = ok ? std::sqrt((*joint_cov)(3 * np + u, 3 * np + u)) : kNaN;
        if (ok && sd < units::deg_to_rad(15.0)) {
          ch.h.heading_rad = std::remainder(ch.psi - kPi, 2.0 * kPi) + kPi;
          ch.h.sigma_heading_rad = sd;
          continue;
        }
        ch.h.source = ChainHeading::Source::kUndetermined;
        ch.h.heading_rad = ch.h.sigma_heading_rad = kNaN;
        ch.h.why = ok ? "the data leave the heading undetermined (sigma " + std::to_string(units::rad_to_deg(sd)) +
                            " deg): its horizontal earth rate widens the gyro sigmas instead"
                      : "the joint fit of the heading did not converge: its horizontal earth rate widens the gyro "
                        "sigmas instead";
        again = true;
      }
      if (!again) {
        if (ok) gyro_uncertainty();
        break;
      }
    }
    if (!ok || !calibration_from_rows(fg, out.gyro, joint_cov ? &*joint_cov : nullptr, np)) {
      out.gyro = TriadCalibration{};
      out.notes.push_back("gyro not fitted: the turns and positions do not determine it (turn about x, y and z)");
    } else {
      for (int k = 0; k < 3; ++k) {
        out.gyro_extra_sigma_radps[k] = std::sqrt(fg[static_cast<size_t>(k)].extra[0]) / raw_per_radps;
        out.gyro_turn_extra_sigma_rad[k] = std::sqrt(fg[static_cast<size_t>(k)].extra[1]) / raw_per_radps;
        out.gyro_drift_walk_radpspsqrts[k] = std::sqrt(fg[static_cast<size_t>(k)].q) / raw_per_radps;
        if (np == 5) out.gyro_drift_radps2[k] = fg[static_cast<size_t>(k)].p[4];
      }
      for (size_t i = 0; i < data.size(); ++i) {
        if (data[i].seg->kind != PositionSegment::Kind::kTurn) continue;
        const Eigen::Vector3d r =
            out.gyro.matrix * (data[i].theta_raw - out.gyro.bias * data[i].T_s) - theta_true_at(i);
        for (int k = 0; k < 3; ++k) out.gyro.residuals.push_back(r[k]);
      }
      set_rms(out.gyro);
    }
    if (!out.gyro.fitted) {
      for (Chain& ch : chains) {
        if (!ch.unknown || ch.h.source == ChainHeading::Source::kUndetermined) continue;
        ch.h.source = ChainHeading::Source::kUndetermined;
        ch.h.heading_rad = ch.h.sigma_heading_rad = kNaN;
        ch.h.why = "the gyro is not fitted";
      }
    }
  }
  if (misfit_only.tau2 != mount.tau2) {
    mount.tau2 = misfit_only.tau2;
    if (!fit_accel()) {
      return Error::bad_input(
          "the labelled positions do not determine the accelerometer calibration with the mountings' misfit");
    }
  }
  // The covariance's degrees of freedom (set_dof): the information on every
  // component from all the rows (the misfit's from both triads), and each
  // triad's derivatives with respect to the components it takes at their
  // estimates (the accelerometers' drift rates are integrated over).
  {
    Theta th = gyro_theta;
    th[0] = mount.tau2;
    std::vector<ShareBlock> blocks;
    Eigen::MatrixXd Aw = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(3 * arows[0].size()), 3 * np);
    bool have = true;
    for (int k = 0; k < 3; ++k) {
      const auto ku = static_cast<size_t>(k);
      th[static_cast<size_t>(comp_q(false, k))] = accel_fits[ku].q;
      th[static_cast<size_t>(comp_extra(false, k, 0))] = accel_fits[ku].extra[0];
      const Mounting mt{mount.tau2, accel_fits[ku].q};
      const auto n = static_cast<Eigen::Index>(arows[ku].size());
      blocks.push_back({whitened_shares(arows[ku], accel_fits[ku].extra, mt),
                        {0, comp_q(false, k), comp_extra(false, k, 0), -1},
                        n});
      const Eigen::MatrixXd d = whitened_design(arows[ku], accel_fits[ku].extra, mt, np);
      if (d.rows() != n || Aw.rows() != 3 * n) {
        have = false;
        break;
      }
      Aw.block(k * n, k * np, n, np) = d;
    }
    if (have) {
      const Eigen::MatrixXd info = reml_information(blocks, Aw) + gyro_info;
      std::vector<int> active;  // components estimated above 0 that the rows inform
      for (int c = 0; c < kComponents; ++c)
        if (th[static_cast<size_t>(c)] > 0.0 && info(c, c) > 0.0) active.push_back(c);
      const auto na = static_cast<Eigen::Index>(active.size());
      Eigen::MatrixXd Ia(na, na);
      for (Eigen::Index a = 0; a < na; ++a)
        for (Eigen::Index b = 0; b < na; ++b)
          Ia(a, b) = info(active[static_cast<size_t>(a)], active[static_cast<size_t>(b)]);
      const Eigen::LDLT<Eigen::MatrixXd> ldlt(Ia);
      const Eigen::MatrixXd Sa = na > 0 && ldlt.info() == Eigen::Success
                                     ? Eigen::MatrixXd(ldlt.solve(Eigen::MatrixXd::Identity(na, na)))
                                     : Eigen::MatrixXd();
      // One triad's dof from the (component, derivative) pairs it takes.
      const auto triad_dof = [&](TriadCalibration& t, const std::vector<std::pair<int, Cov12>>& cg) {
        std::vector<Cov12> G;
        std::vector<Eigen::Index> at;
        for (const auto& [c, dc] : cg) {
          const auto it = std::find(active.begin(), active.end(), c);
          if (it == active.end()) continue;
          G.push_back(dc);
          at.push_back(it - active.begin());
        }
        Eigen::MatrixXd S(static_cast<Eigen::Index>(at.size()), static_cast<Eigen::Index>(at.size()));
        for (size_t a = 0; a < at.size(); ++a)
          for (size_t b = 0; b < at.size(); ++b)
            S(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)) = Sa.size() ? Sa(at[a], at[b]) : kNaN;
        if (S.allFinite()) set_dof(t, G, S);
      };
      const auto accel_cov_at = [&](const Theta& t) -> std::optional<Cov12> {
        std::array<RowFit, 3> fa = accel_fits;
        for (int k = 0; k < 3; ++k) {
          const auto ku = static_cast<size_t>(k);
          const Mounting mt{t[0], t[static_cast<size_t>(comp_q(false, k))]};
          const Extra ex{t[static_cast<size_t>(comp_extra(false, k, 0))], 0.0};
          const RowFit f = solve_weighted(arows[ku], ex, np, false, mt);
          if (!f.ok) return std::nullopt;
          fa[ku].cov = drift_walk ? drift_predictive_cov(arows[ku], ex, np, mt, fa[ku].p, f.cov) : f.cov;
        }
        TriadCalibration c;
        if (!calibration_from_rows(fa, c) || !c.covariance->allFinite()) return std::nullopt;
        return c.covariance;
      };
      std::vector<std::pair<int, Cov12>> accel_G;
      std::vector<int> comps = {0};
      for (int k = 0; k < 3; ++k) {
        if (!drift_walk) comps.push_back(comp_q(false, k));
        comps.push_back(comp_extra(false, k, 0));
      }
      for (const int c : comps) {
        if (!(th[static_cast<size_t>(c)] > 0.0)) continue;
        const std::optional<Cov12> G = log_derivative(accel_cov_at, th, c);
        if (G && G->allFinite()) accel_G.emplace_back(c, *G);
      }
      if (out.accel.fitted) triad_dof(out.accel, accel_G);
      if (out.gyro.fitted) triad_dof(out.gyro, gyro_G);
    }
  }
  // What the record cannot determine is NaN, never 0: with fewer than 6
  // positions the drift's walk is not fitted, and with one mounting a
  // misfit is one rotation of every position, which the misalignments take.
  if (!drift_walk) {
    out.accel_drift_walk_mps2psqrts.setConstant(kNaN);
    out.gyro_drift_walk_radpspsqrts.setConstant(kNaN);
  }
  if (chains.size() < 2) {
    out.mounting_misfit_sigma_rad = kNaN;
    out.notes.push_back(
        "mounting misfit undetermined: one mounting (orientation chain), whose misfit the misalignments take");
  }
  for (const Chain& ch : chains) {
    out.headings.push_back(ch.h);
    if (ch.h.source == ChainHeading::Source::kUndetermined)
      out.notes.push_back("heading of the chain from \"" + ch.h.first_label + "\": " + ch.h.why);
  }
  for (const SegData& d : data) out.segments_with_orientation += oriented(d);
  std::vector<Eigen::Vector3d> theta_true(data.size(), Eigen::Vector3d::Zero());
  for (size_t i = 0; i < data.size(); ++i)
    if (data[i].seg->kind == PositionSegment::Kind::kTurn) theta_true[i] = theta_true_at(i);

  // The rate-test closed form, as a cross-check of the gyro fit.
  {
    std::array<double, 3> raw_pos{}, raw_neg{}, true_pos{}, true_neg{}, t_pos{}, t_neg{};
    for (size_t i = 0; i < data.size(); ++i) {
      const SegData& d = data[i];
      if (d.seg->kind != PositionSegment::Kind::kTurn) continue;
      Eigen::Index k = 0;
      d.seg->turn_axis_b.cwiseAbs().maxCoeff(&k);
      const auto kk = static_cast<size_t>(k);
      const double theta = theta_true[i][k], raw = d.theta_raw[k];
      if (theta > 0)
        raw_pos[kk] += raw, true_pos[kk] += theta, t_pos[kk] += d.T_s;
      else
        raw_neg[kk] += raw, true_neg[kk] += theta, t_neg[kk] += d.T_s;
    }
    bool both_ways = true;
    for (size_t k = 0; k < 3; ++k) both_ways = both_ways && t_pos[k] > 0 && t_neg[k] > 0;
    if (both_ways) {
      TriadCalibration rt;
      rt.matrix.setZero();
      for (size_t k = 0; k < 3; ++k) {
        const double scale = (raw_pos[k] - raw_neg[k]) / (true_pos[k] - true_neg[k]);  // raw per rad
        rt.matrix(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k)) = 1.0 / scale;
        rt.bias[static_cast<Eigen::Index>(k)] =
            (raw_pos[k] + raw_neg[k] - scale * (true_pos[k] + true_neg[k])) / (t_pos[k] + t_neg[k]);
      }
      rt.fitted = true;
      out.gyro_rate_test = rt;
    } else {
      out.notes.push_back("rate-test closed form skipped: not every axis is turned both ways");
    }
  }

  // Per-segment residuals.
  for (size_t i = 0; i < data.size(); ++i) {
    const SegData& d = data[i];
    SegmentResidual r;
    r.label = d.seg->label;
    r.t_begin_s = s[d.seg->begin].t_s;
    r.t_end_s = s[d.seg->end - 1].t_s;
    if (d.seg->kind == PositionSegment::Kind::kStatic) {
      r.residual = out.accel.apply(d.accel.mean) - g * d.seg->up_b;
    } else if (out.gyro.fitted) {
      r.residual = out.gyro.matrix * (d.theta_raw - out.gyro.bias * d.T_s) - theta_true[i];
    }
    out.segments.push_back(r);
  }
  return out;
}

}  // namespace ratebench::estimation
