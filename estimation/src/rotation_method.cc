#include "ratebench/estimation/rotation_method.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numbers>

#include "ratebench/core/attitude.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/allan.h"
#include "ratebench/estimation/coarse_alignment.h"
#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

bool RotationNoise::drift_given() const {
  for (int i = 0; i < 3; ++i) {
    if (std::isfinite(rate_random_walk_radpsps[i]) || std::isfinite(bias_instability_radps[i]) ||
        std::isfinite(gm_sigma_radps[i]))
      return true;
  }
  return false;
}

bool RotationOptions::IsValid(std::string* why) const {
  if (!(std::abs(lat_rad) < units::deg_to_rad(80.0))) {
    if (why) *why = "the rotation method needs |latitude| < 80 deg (the horizontal earth rate vanishes at the poles)";
    return false;
  }
  if (!(check_threshold_rad > 0.0 && min_turn_rad > 0.0 && scale_factor_sigma > 0.0 && table_sigma_rad > 0.0)) {
    if (why) *why = "rotation options: threshold, minimum turn, scale-factor and table sigmas must be positive";
    return false;
  }
  if (!(false_alarm > 0.0 && false_alarm < 0.5)) {
    if (why) *why = "rotation options: the false-alarm rate must lie in (0, 0.5)";
    return false;
  }
  for (int i = 0; i < 3; ++i) {
    const double v[] = {noise.white_radpsqrts[i], noise.rate_random_walk_radpsps[i], noise.bias_instability_radps[i],
                        noise.gm_sigma_radps[i]};
    for (double x : v) {
      if (!std::isnan(x) && !(x >= 0.0 && std::isfinite(x))) {
        if (why) *why = "rotation noise figures must be finite and not negative";
        return false;
      }
    }
    if (std::isfinite(noise.gm_sigma_radps[i]) && !(noise.gm_tau_s[i] > 0.0 && std::isfinite(noise.gm_tau_s[i]))) {
      if (why) *why = "a Gauss-Markov drift needs its time constant (positive)";
      return false;
    }
  }
  return detection.IsValid(why);
}

double RotationChecks::rotation_gap_rad() const { return std::abs(wrap_pi(A_rad - B_rad)); }
double RotationChecks::azimuth_gap_rad() const { return std::abs(wrap_pi(C_rad - D_rad)); }

namespace {

constexpr double kPi = std::numbers::pi;

// Earth rate in the level frame of a body heading psi, and its derivative.
Eigen::Vector3d level_earth_rate(double psi, double lat) {
  const double W = earth::kRate_radps * std::cos(lat);
  return {W * std::cos(psi), -W * std::sin(psi), -earth::kRate_radps * std::sin(lat)};
}
Eigen::Vector3d level_earth_rate_dpsi(double psi, double lat) {
  const double W = earth::kRate_radps * std::cos(lat);
  return {-W * std::sin(psi), -W * std::cos(psi), 0.0};
}

struct Period {
  TriadMean gyro;
  Eigen::Matrix3d C_l_b;  // leveling of the period
  Leveling level;
  double duration_s = 0.0;
};

Period period_of(std::span<const ImuSample> s) {
  Period p;
  p.gyro = triad_mean(s, true);
  const TriadMean acc = triad_mean(s, false);
  p.level = level_from_accel(acc.mean, acc.sigma_mean);
  p.C_l_b = rot_y(p.level.pitch_rad) * rot_x(p.level.roll_rad);
  p.duration_s = s.back().t_s - s.front().t_s;
  return p;
}

// Turn angle about the vertical from integrating the gyros over samples
// [begin, end), relative to NED, starting from C_n_b.
double integrate_turn(std::span<const ImuSample> s, size_t begin, size_t end, Eigen::Matrix3d C_n_b,
                      const Eigen::Vector3d& bias, double lat) {
  const Eigen::Vector3d w_ie_n = earth::earth_rate_n_radps(lat);
  double alpha = 0.0;
  for (size_t k = std::max<size_t>(begin, 1); k < end; ++k) {
    const double dt = s[k].t_s - s[k - 1].t_s;
    const Eigen::Vector3d dtheta_b = (s[k].omega_b_radps - bias - C_n_b.transpose() * w_ie_n) * dt;
    alpha += (C_n_b * dtheta_b).z();
    const double ang = dtheta_b.norm();
    if (ang > 0.0) C_n_b = C_n_b * Eigen::AngleAxisd(ang, dtheta_b / ang).toRotationMatrix();
  }
  return alpha;
}

// Of the angles x + 2 pi k, the one nearest to target.
double nearest_turn(double x, double target) { return x + 2.0 * kPi * std::round((target - x) / (2.0 * kPi)); }

// The drift's generalised covariance of the phase (the integrated rate) at lag t.
double drift_phase_gcov(double t, const RotationNoise& n, int i) {
  const double a = std::abs(t);
  double g = 0.0;
  if (std::isfinite(n.rate_random_walk_radpsps[i]))
    g += n.rate_random_walk_radpsps[i] * n.rate_random_walk_radpsps[i] * a * a * a / 12.0;
  if (std::isfinite(n.bias_instability_radps[i]) && a > 0.0)
    g += n.bias_instability_radps[i] * n.bias_instability_radps[i] * a * a * std::log(a) / (2.0 * kPi);
  if (std::isfinite(n.gm_sigma_radps[i])) {
    const double tau = n.gm_tau_s[i], s2 = n.gm_sigma_radps[i] * n.gm_sigma_radps[i];
    // expm1 keeps the small-lag terms, which nearly cancel, exact.
    g -= s2 * tau * tau * (a / tau + std::expm1(-a / tau));
  }
  return g;
}

// Drift figures from the data: an Allan fit of the static periods pooled,
// per axis; a term is used only when its variance is resolved to 5 sigma,
// i.e. its coefficient to 10 (a spurious one would inflate that axis's
// sigmas several times).
RotationNoise drift_from_data(std::span<const ImuSample> s, const std::vector<Interval>& periods, double dt,
                              std::string* source) {
  RotationNoise out;
  std::string used;
  for (int i = 0; i < 3; ++i) {
    std::map<size_t, std::array<double, 4>> pool;  // m -> sum terms*avar, terms, edf, tau
    int alpha = 0;
    for (const Interval& p : periods) {
      std::vector<double> x(p.size());
      for (size_t k = 0; k < p.size(); ++k) x[k] = s[p.begin + k].omega_b_radps[i];
      Result<AllanCurve> c = allan_deviation(x, dt);
      if (!c) continue;
      for (size_t j = 0; j < c->m.size(); ++j) {
        auto& e = pool[c->m[j]];
        const double terms = static_cast<double>(c->terms[j]);
        e[0] += terms * c->adev[j] * c->adev[j];
        e[1] += terms;
        e[2] += c->edf[j];
        e[3] = c->tau_s[j];
        alpha = c->alpha[j];
      }
    }
    if (pool.size() < 4) continue;
    AllanCurve curve;
    for (const auto& [m, e] : pool) {
      curve.m.push_back(m);
      curve.tau_s.push_back(e[3]);
      curve.adev.push_back(std::sqrt(e[0] / e[1]));
      curve.adev_lo.push_back(0.0);
      curve.adev_hi.push_back(0.0);
      curve.terms.push_back(static_cast<size_t>(e[1]));
      curve.edf.push_back(e[2]);
      curve.alpha.push_back(alpha);
      curve.alpha_identified.push_back(true);
    }
    const NoiseTerms nt = fit_noise_terms(curve);
    const auto strong = [](const NoiseTermEstimate& t) {
      return t.resolved && std::isfinite(t.sigma) && t.value > 10.0 * t.sigma;
    };
    if (strong(nt.K_term)) out.rate_random_walk_radpsps[i] = nt.K_term.value, used += std::string(1, "xyz"[i]) + ":K ";
    if (strong(nt.B_term)) out.bias_instability_radps[i] = nt.B_term.value, used += std::string(1, "xyz"[i]) + ":B ";
  }
  *source = used.empty() ? "none: the static periods do not resolve a drift (give the unit's figures if it drifts "
                           "more than its white noise over the periods)"
                         : "data (" + used.substr(0, used.size() - 1) + ")";
  return out;
}

struct Fit {
  Eigen::VectorXd theta;
  Eigen::MatrixXd cov;
  Eigen::VectorXd r;  // whitened residuals
  double chi2 = 0.0;
};

}  // namespace

Eigen::MatrixXd drift_mean_covariance(const std::vector<double>& start_s, const std::vector<double>& end_s,
                                      const RotationNoise& noise, int axis) {
  const size_t K = start_s.size();
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(K), static_cast<Eigen::Index>(K));
  for (size_t j = 0; j < K; ++j) {
    for (size_t k = 0; k < K; ++k) {
      const double sj = start_s[j], ej = end_s[j], sk = start_s[k], ek = end_s[k];
      const double g = drift_phase_gcov(ej - ek, noise, axis) - drift_phase_gcov(ej - sk, noise, axis) -
                       drift_phase_gcov(sj - ek, noise, axis) + drift_phase_gcov(sj - sk, noise, axis);
      G(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(k)) = g / ((ej - sj) * (ek - sk));
    }
  }
  return G;
}

Result<RotationResult> rotation_method(std::span<const ImuSample> s, const RotationOptions& o,
                                       std::span<const double> table_deg) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  if (!table_deg.empty() && table_deg.size() != s.size())
    return Error::bad_input("rotation method: table_deg has " + std::to_string(table_deg.size()) + " values for " +
                            std::to_string(s.size()) + " samples");
  Result<std::vector<Interval>> statics = detect_static(s, o.detection);
  if (!statics) return statics.error();
  const double lat = o.lat_rad;
  const double W = earth::kRate_radps * std::cos(lat);
  const std::vector<Interval>& iv = *statics;
  const size_t K = iv.size();
  const auto no_turn = [&] {
    return Error::bad_input("no turn found: the rotation method needs a static record (2-3 min), a turn of at least " +
                            std::to_string(units::rad_to_deg(o.min_turn_rad)) +
                            " deg (90 deg or more is best) about the vertical, and a second static record; found " +
                            std::to_string(K) + " static interval(s)");
  };
  if (K < 2) return no_turn();

  std::vector<Period> P(K);
  for (size_t k = 0; k < K; ++k) P[k] = period_of(s.subspan(iv[k].begin, iv[k].size()));
  std::vector<double> B(K - 1);
  for (size_t j = 0; j + 1 < K; ++j)
    B[j] = integrate_turn(s, iv[j].end, iv[j + 1].begin, P[j].C_l_b.transpose(), Eigen::Vector3d::Zero(), lat);
  // The closed form's turn: the first of min_turn or more.
  size_t kb = K;
  for (size_t j = 0; j + 1 < K && kb == K; ++j) {
    if (std::abs(B[j]) >= o.min_turn_rad) kb = j;
  }
  if (kb == K) return no_turn();

  RotationResult out;
  out.before = iv[kb];
  out.after = iv[kb + 1];
  const Period& p1 = P[kb];
  const Period& p2 = P[kb + 1];

  // Closed form, iterated for the tilt compensation.
  const Eigen::Matrix3d C_b_l1 = p1.C_l_b.transpose(), C_b_l2 = p2.C_l_b.transpose();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  double psi = 0.0, alpha = B[kb], psi_C = 0.0, psi_D = 0.0, z_change = 0.0, Bk = B[kb];
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();
  for (int it = 0; it < 4; ++it) {
    const Eigen::Vector3d u1 = level_earth_rate(psi, lat), u2 = level_earth_rate(psi + alpha, lat);
    const Eigen::Vector3d w1 = p1.gyro.mean - (C_b_l1 - I) * u1;
    const Eigen::Vector3d w2 = p2.gyro.mean - (C_b_l2 - I) * u2;
    const double a = (w2.x() - w1.x()) / W, b = (w2.y() - w1.y()) / W;
    const double h = std::asin(std::min(1.0, 0.5 * std::hypot(a, b)));
    Bk = integrate_turn(s, out.before.end, out.after.begin, rot_z(psi) * p1.C_l_b, bias, lat);
    double best = 0.0, dist = INFINITY;
    for (double cand : {2 * h, -2 * h, 2 * kPi - 2 * h, -(2 * kPi - 2 * h)}) {
      const double c = nearest_turn(cand, Bk);
      if (std::abs(c - Bk) < dist) dist = std::abs(c - Bk), best = c;
    }
    alpha = best;
    const double sh = std::sin(0.5 * alpha);
    if (std::abs(sh) < 0.1) {
      return Error::bad_input("the turn is too close to a full revolution (" +
                              std::to_string(units::rad_to_deg(alpha)) +
                              " deg): bias and azimuth are unobservable; turn 90 to 270 deg");
    }
    const double c = std::atan2(-a / sh, -b / sh);
    psi = c - 0.5 * alpha;
    // Check 2: with the integrated turn B, the x equation alone gives
    // sin(psi + B/2) = -a / (2 sin(B/2)) (C) and the y equation alone
    // cos(psi + B/2) = -b / (2 sin(B/2)) (D); of their two branches each, the
    // pair that agrees best.
    const double sB = 2.0 * std::sin(0.5 * Bk);
    const double cx = std::asin(std::clamp(-a / sB, -1.0, 1.0)), cy = std::acos(std::clamp(-b / sB, -1.0, 1.0));
    double gap = INFINITY;
    for (double px : {cx, kPi - cx}) {
      for (double py : {cy, -cy}) {
        if (std::abs(wrap_pi(px - py)) < gap)
          gap = std::abs(wrap_pi(px - py)), psi_C = px - 0.5 * Bk, psi_D = py - 0.5 * Bk;
      }
    }
    z_change = w2.z() - w1.z();
    bias = 0.5 * ((w1 - level_earth_rate(psi, lat)) + (w2 - level_earth_rate(psi + alpha, lat)));
  }
  out.closed_form.azimuth_rad = wrap_two_pi(psi);
  out.closed_form.rotation_rad = alpha;
  out.closed_form.gyro_bias_radps = bias;
  out.checks.A_rad = alpha;
  out.checks.B_rad = Bk;
  out.checks.C_rad = wrap_two_pi(psi_C);
  out.checks.D_rad = wrap_two_pi(psi_D);
  out.checks.threshold_rad = o.check_threshold_rad;
  out.checks.rotation_ok = out.checks.rotation_gap_rad() < o.check_threshold_rad;
  out.checks.azimuth_ok = out.checks.azimuth_gap_rad() < o.check_threshold_rad;
  out.checks.z_change_radps = z_change;
  out.roll_before_rad = p1.level.roll_rad;
  out.pitch_before_rad = p1.level.pitch_rad;
  out.roll_after_rad = p2.level.roll_rad;
  out.pitch_after_rad = p2.level.pitch_rad;

  // ---- noise of the static means: white, and the drift between the periods
  const double dt = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
  RotationNoise drift = o.noise;
  if (o.noise.drift_given()) {
    out.test.drift_source = "given";
  } else {
    drift = drift_from_data(s, iv, dt, &out.test.drift_source);
  }
  const bool white_given = o.noise.white_radpsqrts.allFinite();
  out.test.white_source = white_given ? "given" : "data";
  std::vector<double> t0(K), t1(K), wts(K);
  double T_all = 0.0;
  for (size_t k = 0; k < K; ++k) {
    t0[k] = iv[k].t_begin_s;
    t1[k] = iv[k].t_end_s;
    T_all += t1[k] - t0[k];
  }
  for (size_t k = 0; k < K; ++k) wts[k] = (t1[k] - t0[k]) / T_all;
  const Eigen::Index Ki = static_cast<Eigen::Index>(K);
  const Eigen::MatrixXd Pr = Eigen::MatrixXd::Identity(Ki, Ki) -
                             Eigen::VectorXd::Ones(Ki) * Eigen::Map<Eigen::VectorXd>(wts.data(), Ki).transpose();
  std::vector<Eigen::Vector3d> sig_w(K);
  for (size_t k = 0; k < K; ++k) {
    for (int i = 0; i < 3; ++i) {
      sig_w[k][i] = white_given ? o.noise.white_radpsqrts[i] / std::sqrt(P[k].duration_s)
                                : std::max(P[k].gyro.sigma_mean[i], 1e-15);
    }
  }
  std::array<Eigen::MatrixXd, 3> Sigma, Linv;
  std::array<Eigen::MatrixXd, 3> Drift;
  for (int i = 0; i < 3; ++i) {
    Drift[i] = Pr * drift_mean_covariance(t0, t1, drift, i) * Pr.transpose();
    Sigma[i] = Drift[i];
    for (size_t k = 0; k < K; ++k)
      Sigma[i](static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(k)) += sig_w[k][i] * sig_w[k][i];
    Eigen::LLT<Eigen::MatrixXd> llt(Sigma[i]);
    if (llt.info() != Eigen::Success)
      return Error::bad_input("rotation method: the noise covariance is not positive definite");
    Linv[i] = llt.matrixL().solve(Eigen::MatrixXd::Identity(Ki, Ki));
  }
  {
    const auto b1 = static_cast<Eigen::Index>(kb), b2 = b1 + 1;
    out.checks.sigma_z_change_radps =
        std::sqrt(std::max(0.0, Sigma[2](b1, b1) + Sigma[2](b2, b2) - 2.0 * Sigma[2](b1, b2)));
    for (int i = 0; i < 3; ++i)
      out.sigma_drift_change_radps[i] =
          std::sqrt(std::max(0.0, Drift[i](b1, b1) + Drift[i](b2, b2) - 2.0 * Drift[i](b1, b2)));
  }
  // 3 sigma, and never tighter than 0.001 deg/h (the second-order tilt terms
  // the compensation leaves).
  out.checks.z_ok = std::abs(z_change) < std::max(3.0 * out.checks.sigma_z_change_radps, 4.8e-9);

  // ---- the table's encoder
  std::vector<double> tab_mean(K, 0.0), tab_sd(K, 0.0);
  const bool has_table = !table_deg.empty();
  if (has_table) {
    for (size_t k = 0; k < K; ++k) {
      std::vector<double> x(table_deg.begin() + static_cast<std::ptrdiff_t>(iv[k].begin),
                            table_deg.begin() + static_cast<std::ptrdiff_t>(iv[k].end));
      for (double& v : x) v = units::deg_to_rad(v);
      // Median and the median absolute deviation (as a sigma): a stale or
      // dropped encoder reading in a record does not move the period's angle.
      const auto median = [](std::vector<double> v) {
        std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
        return v[v.size() / 2];
      };
      tab_mean[k] = median(x);
      std::vector<double> dev(x.size());
      for (size_t i = 0; i < x.size(); ++i) dev[i] = std::abs(x[i] - tab_mean[k]);
      tab_sd[k] = 1.4826 * median(dev);
    }
    double dot = 0.0;
    for (size_t j = 0; j + 1 < K; ++j) dot += (tab_mean[j + 1] - tab_mean[j]) * B[j];
    out.table_reversed = dot < 0.0;
  }
  std::vector<double> E(K - 1, 0.0), sE(K - 1, 0.0);

  // ---- least squares
  // theta: psi_1, alpha_1..alpha_{K-1}, b (3), s.
  const Eigen::Index np = Ki + 4, ib = Ki, is = Ki + 3;
  const Eigen::Index nr = 3 * Ki + (Ki - 1) + 1 + (has_table ? Ki - 1 : 0);
  Eigen::VectorXd theta(np);
  {
    double psi1 = psi;
    for (size_t j = 0; j < kb; ++j) psi1 -= B[j];
    theta(0) = psi1;
    for (size_t j = 0; j + 1 < K; ++j) theta(1 + static_cast<Eigen::Index>(j)) = j == kb ? alpha : B[j];
    theta.segment<3>(ib) = bias;
    theta(is) = 0.0;
  }
  std::vector<double> sB(K - 1), Tgap(K - 1);
  const auto heading = [&](const Eigen::VectorXd& th, size_t k) {
    double h = th(0);
    for (size_t j = 0; j < k; ++j) h += th(1 + static_cast<Eigen::Index>(j));
    return h;
  };
  const auto evaluate = [&](const Eigen::VectorXd& th, Eigen::VectorXd& r, Eigen::MatrixXd& J) {
    r.setZero(nr);
    J.setZero(nr, np);
    // Static rows, axis-major, whitened per axis.
    for (int i = 0; i < 3; ++i) {
      Eigen::VectorXd ri(Ki);
      Eigen::MatrixXd Ji = Eigen::MatrixXd::Zero(Ki, np);
      for (size_t k = 0; k < K; ++k) {
        const Eigen::Index kk = static_cast<Eigen::Index>(k);
        const double h = heading(th, k);
        const Eigen::Matrix3d C = P[k].C_l_b.transpose();
        ri(kk) = (C * level_earth_rate(h, lat))[i] + th(ib + i) - P[k].gyro.mean[i];
        const double d = (C * level_earth_rate_dpsi(h, lat))[i];
        Ji(kk, 0) = d;
        for (size_t j = 0; j < k; ++j) Ji(kk, 1 + static_cast<Eigen::Index>(j)) = d;
        Ji(kk, ib + i) = 1.0;
      }
      r.segment(i * Ki, Ki) = Linv[static_cast<size_t>(i)] * ri;
      J.middleRows(i * Ki, Ki) = Linv[static_cast<size_t>(i)] * Ji;
    }
    Eigen::Index row = 3 * Ki;
    for (size_t j = 0; j + 1 < K; ++j, ++row) {
      const Eigen::Index a = 1 + static_cast<Eigen::Index>(j);
      r(row) = ((1.0 + th(is)) * th(a) - B[j]) / sB[j];
      J(row, a) = (1.0 + th(is)) / sB[j];
      J(row, is) = th(a) / sB[j];
    }
    r(row) = th(is) / o.scale_factor_sigma;
    J(row, is) = 1.0 / o.scale_factor_sigma;
    ++row;
    if (has_table) {
      for (size_t j = 0; j + 1 < K; ++j, ++row) {
        const Eigen::Index a = 1 + static_cast<Eigen::Index>(j);
        r(row) = (th(a) - E[j]) / sE[j];
        J(row, a) = 1.0 / sE[j];
      }
    }
  };
  Fit fit;
  for (int pass = 0; pass < 2; ++pass) {
    // The turns, integrated with the current heading and bias; their sigmas.
    for (size_t j = 0; j + 1 < K; ++j) {
      const double h = heading(theta, j);
      B[j] = integrate_turn(s, iv[j].end, iv[j + 1].begin, rot_z(h) * P[j].C_l_b, Eigen::Vector3d(theta.segment<3>(ib)),
                            lat);
      Tgap[j] = iv[j + 1].t_begin_s - iv[j].t_end_s;
      const double Nz2 = 0.5 * (sig_w[j].z() * sig_w[j].z() * P[j].duration_s +
                                sig_w[j + 1].z() * sig_w[j + 1].z() * P[j + 1].duration_s);
      const double sbz = std::max(sig_w[j].z(), sig_w[j + 1].z());
      sB[j] = std::sqrt(Nz2 * Tgap[j] + std::pow(sbz * Tgap[j], 2) + 1e-18);
      if (has_table) {
        const double e = (tab_mean[j + 1] - tab_mean[j]) * (out.table_reversed ? -1.0 : 1.0);
        E[j] = nearest_turn(e, B[j]);
        sE[j] =
            std::sqrt(o.table_sigma_rad * o.table_sigma_rad + tab_sd[j] * tab_sd[j] + tab_sd[j + 1] * tab_sd[j + 1]);
      }
    }
    if (pass == 0) {
      for (size_t j = 0; j + 1 < K; ++j) {
        if (j != kb) theta(1 + static_cast<Eigen::Index>(j)) = has_table ? E[j] : B[j];
      }
    }
    Eigen::VectorXd r;
    Eigen::MatrixXd J;
    evaluate(theta, r, J);
    double chi2 = r.squaredNorm();
    for (int it = 0; it < 50; ++it) {
      const Eigen::MatrixXd H = J.transpose() * J;
      const Eigen::VectorXd dh = H.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
      Eigen::LDLT<Eigen::MatrixXd> ldlt(dh.asDiagonal() * H * dh.asDiagonal());
      if (ldlt.info() != Eigen::Success) return Error::bad_input("rotation least squares: singular normal equations");
      const Eigen::VectorXd step = dh.asDiagonal() * ldlt.solve(-(dh.asDiagonal() * (J.transpose() * r)));
      if (!step.allFinite()) return Error::bad_input("rotation least squares: the step is not finite");
      double lambda = 1.0;
      Eigen::VectorXd th_new, r_new;
      Eigen::MatrixXd J_new;
      double chi2_new = chi2;
      for (int half = 0; half < 30; ++half, lambda *= 0.5) {
        th_new = theta + lambda * step;
        evaluate(th_new, r_new, J_new);
        chi2_new = r_new.squaredNorm();
        if (chi2_new <= chi2 * (1.0 + 1e-12)) break;
      }
      const double gain = chi2 - chi2_new;
      theta = th_new, r = r_new, J = J_new, chi2 = chi2_new;
      if (std::abs(gain) < 1e-10 * (1.0 + chi2) && step.dot(H * step) < 1e-12) break;
    }
    // Conditioning judged on the normal equations scaled to a unit diagonal
    // (the parameters' units differ by orders of magnitude).
    const Eigen::MatrixXd H = J.transpose() * J;
    const Eigen::VectorXd d = H.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd Hs = d.asDiagonal() * H * d.asDiagonal();
    Eigen::LDLT<Eigen::MatrixXd> ldlt(Hs);
    if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-13))
      return Error::bad_input("rotation least squares: singular covariance (the headings do not separate the biases)");
    fit.cov = d.asDiagonal() * ldlt.solve(Eigen::MatrixXd::Identity(np, np)) * d.asDiagonal();
    if (!fit.cov.allFinite()) return Error::bad_input("rotation least squares: the covariance is not finite");
    fit.theta = theta;
    fit.r = r;
    fit.chi2 = chi2;
  }
  if (!std::isfinite(fit.chi2)) return Error::bad_input("rotation least squares: the residuals are not finite");

  // ---- the test
  RotationTest& t = out.test;
  t.chi2 = fit.chi2;
  t.dof = static_cast<int>(nr - np);
  t.false_alarm = o.false_alarm;
  t.chi2_limit = chi_square_quantile_exact(1.0 - o.false_alarm, t.dof);
  t.p_value = chi_square_survival(fit.chi2, t.dof);
  t.usable = t.p_value >= o.false_alarm;

  // ---- results
  const Eigen::MatrixXd& C = fit.cov;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(np);
  g(0) = 1.0;
  for (size_t j = 0; j < kb; ++j) g(1 + static_cast<Eigen::Index>(j)) = 1.0;
  RotationEstimate& ls = out.least_squares;
  ls.azimuth_rad = wrap_two_pi(heading(fit.theta, kb));
  ls.sigma_azimuth_rad = std::sqrt(g.dot(C * g));
  const Eigen::Index ia = 1 + static_cast<Eigen::Index>(kb);
  ls.rotation_rad = fit.theta(ia);
  ls.sigma_rotation_rad = std::sqrt(C(ia, ia));
  ls.gyro_bias_radps = fit.theta.segment<3>(ib);
  for (int i = 0; i < 3; ++i) ls.sigma_gyro_bias_radps[i] = std::sqrt(C(ib + i, ib + i));
  out.scale_factor_error = fit.theta(is);
  out.sigma_scale_factor_error = std::sqrt(C(is, is));
  out.periods.resize(K);
  for (size_t k = 0; k < K; ++k) {
    RotationPeriod& pk = out.periods[k];
    pk.interval = iv[k];
    pk.roll_rad = P[k].level.roll_rad;
    pk.pitch_rad = P[k].level.pitch_rad;
    pk.gyro_mean_radps = P[k].gyro.mean;
    pk.sigma_white_radps = sig_w[k];
    const double h = heading(fit.theta, k);
    pk.heading_rad = wrap_two_pi(h);
    pk.residual_radps = P[k].gyro.mean - (P[k].C_l_b.transpose() * level_earth_rate(h, lat) + ls.gyro_bias_radps);
    pk.has_table = has_table;
    pk.table_rad = tab_mean[k];
  }
  out.turns.resize(K - 1);
  for (size_t j = 0; j + 1 < K; ++j) {
    RotationTurn& tj = out.turns[j];
    const Eigen::Index a = 1 + static_cast<Eigen::Index>(j);
    tj.integrated_rad = B[j];
    tj.sigma_integrated_rad = std::hypot(sB[j], o.scale_factor_sigma * B[j]);
    tj.has_table = has_table;
    tj.table_rad = E[j];
    tj.sigma_table_rad = sE[j];
    tj.fitted_rad = fit.theta(a);
    tj.sigma_fitted_rad = std::sqrt(C(a, a));
    tj.duration_s = Tgap[j];
  }
  const double N_est = 0.5 * (sig_w[kb].z() * std::sqrt(p1.duration_s) + sig_w[kb + 1].z() * std::sqrt(p2.duration_s));
  out.azimuth_floor_rad = N_est * std::sqrt(1.0 / p1.duration_s + 1.0 / p2.duration_s) /
                          (2.0 * std::abs(std::sin(0.5 * ls.rotation_rad)) * W);
  return out;
}

}  // namespace ratebench::estimation
