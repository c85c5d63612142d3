#include "ratebench/estimation/rate_test.h"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <vector>

#include "ratebench/core/earth.h"
#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

namespace {

std::optional<double> parse_degps(std::string_view s) {
  double v = 0.0;
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (b < e && *b == '+') ++b;  // from_chars takes no sign '+'
  const auto [p, ec] = std::from_chars(b, e, v);
  if (b == e || ec != std::errc() || p != e || !std::isfinite(v)) return std::nullopt;
  return v;
}

void why(std::string& out, const std::string& reason) { out += (out.empty() ? "" : "; ") + reason; }

}  // namespace

std::optional<RateLabel> parse_rate_label(const std::string& label) {
  if (label.rfind("rate:", 0) != 0) return std::nullopt;
  std::string_view rest(label);
  rest.remove_prefix(5);
  RateLabel out;
  if (const size_t colon = rest.find(':'); colon != std::string_view::npos) {
    std::string_view axis = rest.substr(0, colon);
    rest.remove_prefix(colon + 1);
    if (!axis.empty() && (axis[0] == '+' || axis[0] == '-')) {
      out.sign = axis[0] == '-' ? -1.0 : 1.0;
      axis.remove_prefix(1);
    }
    if (axis.size() != 1 || axis[0] < 'x' || axis[0] > 'z') return std::nullopt;
    out.body_axis = axis[0] - 'x';
  }
  const std::optional<double> r = parse_degps(rest);
  if (!r) return std::nullopt;
  out.rate_degps = *r;
  return out;
}

std::optional<double> parse_rate_label_degps(const std::string& label) {
  const std::optional<RateLabel> l = parse_rate_label(label);
  return l ? std::optional<double>(l->rate_degps) : std::nullopt;
}

std::optional<double> earth_rate_along_table_axis_radps(int table_axis, double outer_rad,
                                                        std::optional<double> heading_rad, double lat_rad) {
  // Axis direction in the base's level frame (x at the heading), then NED.
  const Eigen::Vector3d a_level =
      table_axis == 0 ? Eigen::Vector3d(0.0, -std::sin(outer_rad), std::cos(outer_rad)) : Eigen::Vector3d::UnitX();
  const double horizontal = std::hypot(a_level.x(), a_level.y());
  const Eigen::Vector3d w_n = earth::earth_rate_n_radps(lat_rad);
  if (horizontal < 1e-9) return w_n.z() * a_level.z();
  if (!heading_rad) return std::nullopt;
  const double c = std::cos(*heading_rad), s = std::sin(*heading_rad);
  const Eigen::Vector3d a_n(c * a_level.x() - s * a_level.y(), s * a_level.x() + c * a_level.y(), a_level.z());
  return w_n.dot(a_n);
}

Result<RateScaleFit> fit_rate_scale(std::span<const RatePoint> points, const Eigen::MatrixXd& drift_cov) {
  const size_t n = points.size();
  const Eigen::Index ni = static_cast<Eigen::Index>(n);
  if (drift_cov.size() > 0 && (drift_cov.rows() != ni || drift_cov.cols() != ni || !drift_cov.allFinite()))
    return Error::bad_input("the rate test's drift covariance is not one finite n x n matrix for its n rates");
  RateScaleFit r;
  r.points = n;
  bool earth_known = n > 0;
  std::vector<double> x(n), y(n), s(n), st(n);
  bool weighted = true;
  for (size_t i = 0; i < n; ++i) {
    const RatePoint& p = points[i];
    const bool has_earth = std::isfinite(p.earth_radps);
    earth_known = earth_known && has_earth;
    x[i] = (std::isfinite(p.table_radps) ? p.table_radps : p.commanded_radps) + (has_earth ? p.earth_radps : 0.0);
    y[i] = p.measured_radps;
    s[i] = p.sigma_radps;
    st[i] = std::isfinite(p.sigma_table_radps) && p.sigma_table_radps > 0.0 ? p.sigma_table_radps : 0.0;
    weighted = weighted && std::isfinite(s[i]) && s[i] > 0.0;
  }
  // Distinct inputs (within a part per billion of full scale) and their signs.
  double full = 0.0;
  for (double v : x) full = std::max(full, std::abs(v));
  std::vector<double> distinct;
  for (double v : x) {
    if (std::none_of(distinct.begin(), distinct.end(), [&](double d) { return std::abs(d - v) <= 1e-9 * full; }))
      distinct.push_back(v);
  }
  if (distinct.size() < 2 || !(full > 0.0)) {
    return Error::bad_input("the rate test needs records at two different rates or more");
  }
  const bool both_signs = std::any_of(x.begin(), x.end(), [](double v) { return v > 0; }) &&
                          std::any_of(x.begin(), x.end(), [](double v) { return v < 0; });
  // [1, x, |x|] has rank 3 only with a third distinct rate beside one of each sign.
  const bool fit_asymmetry = both_signs && distinct.size() >= 3;
  const int p = fit_asymmetry ? 3 : 2;
  Eigen::MatrixXd X(n, p);
  Eigen::VectorXd Y(n), var(n);
  for (size_t i = 0; i < n; ++i) {
    X(i, 0) = 1.0, X(i, 1) = x[i];
    if (fit_asymmetry) X(i, 2) = std::abs(x[i]);
    Y[i] = y[i];
    var[i] = weighted ? s[i] * s[i] : 1.0;
  }
  // The standard's least-squares line: every rate weighs the same, so what
  // the fit estimates (the projection of the response on [1, x, |x|]) does
  // not move with the noise of the sigmas; those enter the covariance,
  // C = A X^T Sigma X A with A = (X^T X)^-1. Columns scaled to unit size so
  // the normal equations stay well conditioned (rad/s is small).
  Eigen::VectorXd col(p);
  for (int j = 0; j < p; ++j) col[j] = std::max(X.col(j).cwiseAbs().maxCoeff(), 1e-300);
  const Eigen::MatrixXd Xs = X * col.cwiseInverse().asDiagonal();
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(Xs.transpose() * Xs);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() ||
      ldlt.vectorD().minCoeff() <= 1e-12 * ldlt.vectorD().maxCoeff())
    return Error::bad_input("the rate test's fit is singular (the rates do not separate bias and scale factor)");
  const Eigen::MatrixXd As = ldlt.solve(Eigen::MatrixXd::Identity(p, p));
  const Eigen::MatrixXd A = col.cwiseInverse().asDiagonal() * As * col.cwiseInverse().asDiagonal();
  const Eigen::VectorXd beta = A * (X.transpose() * Y);
  const Eigen::VectorXd res = Y - X * beta;
  r.chi2 = res.cwiseProduct(res).cwiseQuotient(var).sum();
  r.dof = static_cast<int>(n) - p;
  r.weighted = weighted;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // Unknown sigmas: one common variance from the residuals (which then also
  // carry any nonlinearity), none without a degree of freedom.
  if (!weighted) {
    var.setConstant(r.dof > 0 ? r.chi2 / r.dof : nan);
    why(r.undetermined, r.dof > 0 ? "the rates' sigmas are unknown: sigmas from the residuals"
                                  : "the rates' sigmas are unknown and no degree of freedom is left");
  }
  const double S = beta[1];
  // The means' covariance: their own sigmas, the table's through the slope,
  // and the drift between the records (with stated sigmas only: a common
  // variance from the residuals holds all the scatter already).
  Eigen::MatrixXd Sigma = var.asDiagonal();
  if (weighted) {
    for (Eigen::Index i = 0; i < ni; ++i)
      Sigma(i, i) += S * S * st[static_cast<size_t>(i)] * st[static_cast<size_t>(i)];
    if (drift_cov.size() > 0) Sigma += 0.5 * (drift_cov + drift_cov.transpose());
  }
  const Eigen::MatrixXd AXt = A * X.transpose();  // beta = AXt Y
  const Eigen::MatrixXd C = AXt * Sigma * AXt.transpose();
  r.scale_factor = S - 1.0;
  r.sigma_scale_factor = std::sqrt(C(1, 1));
  r.bias_radps = beta[0];
  r.sigma_bias_radps = std::sqrt(C(0, 0));
  r.earth_removed = earth_known;
  if (!earth_known) {
    r.sigma_bias_radps = nan;
    why(r.undetermined, "bias: the earth's rate along the axis is unknown (the table's heading is needed)");
  }
  if (fit_asymmetry) {
    const double a = beta[2];
    r.asymmetry = 2.0 * a / S;
    const Eigen::Vector2d g(-2.0 * a / (S * S), 2.0 / S);  // d A / d (S, a)
    r.sigma_asymmetry = std::sqrt(g.dot(C.block<2, 2>(1, 1) * g));
  } else {
    r.asymmetry = r.sigma_asymmetry = nan;
    why(r.undetermined, both_signs ? "asymmetry: one rate of each sign does not separate it from the bias"
                                   : "asymmetry: the rates have one sign only");
  }
  r.full_scale_radps = full;
  const double fs_out = std::abs(S) * full;
  if (r.dof > 0) {
    Eigen::Index j = 0;
    res.cwiseAbs().maxCoeff(&j);
    r.nonlinearity = std::abs(res[j]) / fs_out;
    r.nonlinearity_at_radps = x[static_cast<size_t>(j)];
    // r = (I - H) Y with H = X A X^T: Var(r_j) = ((I - H) Sigma (I - H)^T)_jj.
    Eigen::VectorXd e = -X * AXt.col(j);
    e[j] += 1.0;
    const double var_res = e.dot(Sigma * e);
    r.sigma_nonlinearity = var_res > 0.0 ? std::sqrt(var_res) / fs_out : nan;
    if (!(var_res > 0.0)) why(r.undetermined, "nonlinearity: the worst rate's residual is fixed by the fit");
  } else {
    r.nonlinearity = r.sigma_nonlinearity = nan;
    why(r.undetermined, "nonlinearity: no degree of freedom is left after the fit (more distinct rates are needed)");
  }
  r.linearity = r.nonlinearity;
  return r;
}

Result<RateScaleFit> rate_test_axis(std::span<const RateRecord> records, const RotationNoise& drift, int axis) {
  if (axis < 0 || axis > 2) return Error::bad_input("the rate test's drift axis must be 0, 1 or 2");
  std::vector<RatePoint> pts;
  pts.reserve(records.size());
  std::vector<double> t0, t1;
  bool spans = true;
  for (const RateRecord& rec : records) {
    if (rec.gyro_radps.empty()) return Error::bad_input("a rate record without gyro samples");
    const SeriesMean m = series_mean(rec.gyro_radps);
    pts.push_back({rec.commanded_radps, m.mean, m.sigma_mean, rec.table_radps, rec.earth_radps, rec.sigma_table_radps});
    spans = spans && std::isfinite(rec.t_begin_s) && std::isfinite(rec.t_end_s) && rec.t_end_s > rec.t_begin_s;
    t0.push_back(rec.t_begin_s);
    t1.push_back(rec.t_end_s);
  }
  const bool figures = std::isfinite(drift.rate_random_walk_radpsps[axis]) ||
                       std::isfinite(drift.bias_instability_radps[axis]) ||
                       (std::isfinite(drift.gm_sigma_radps[axis]) && drift.gm_tau_s[axis] > 0.0);
  if (!figures || !spans) {
    Result<RateScaleFit> f = fit_rate_scale(pts);
    if (f) f->drift_source = !figures ? "none: no drift figures" : "none: the records' spans are not known";
    return f;
  }
  // As the rotation method: G of the record means, relative to their mean
  // weighted by length (the bias is the one averaged over the records).
  const Eigen::Index n = static_cast<Eigen::Index>(records.size());
  Eigen::VectorXd w(n);
  for (Eigen::Index k = 0; k < n; ++k) w[k] = t1[static_cast<size_t>(k)] - t0[static_cast<size_t>(k)];
  w /= w.sum();
  const Eigen::MatrixXd P = Eigen::MatrixXd::Identity(n, n) - Eigen::VectorXd::Ones(n) * w.transpose();
  const Eigen::MatrixXd G = P * drift_mean_covariance(t0, t1, drift, axis) * P.transpose();
  Result<RateScaleFit> f = fit_rate_scale(pts, G);
  if (f) f->drift_source = f->weighted ? "given" : "none: the rates' sigmas are from the residuals";
  return f;
}

}  // namespace ratebench::estimation
