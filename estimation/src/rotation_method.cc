#include "ratebench/estimation/rotation_method.h"

#include <ceres/ceres.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "ratebench/core/attitude.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/coarse_alignment.h"
#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

bool RotationOptions::IsValid(std::string* why) const {
  if (!(std::abs(lat_rad) < units::deg_to_rad(80.0))) {
    if (why) *why = "the rotation method needs |latitude| < 80 deg (the horizontal earth rate vanishes at the poles)";
    return false;
  }
  if (!(check_threshold_rad > 0.0 && min_turn_rad > 0.0 && scale_factor_sigma >= 0.0)) {
    if (why) *why = "rotation options: threshold and minimum turn must be positive";
    return false;
  }
  return detection.IsValid(why);
}

double RotationChecks::rotation_gap_rad() const { return std::abs(wrap_pi(A_rad - B_rad)); }
double RotationChecks::azimuth_gap_rad() const { return std::abs(wrap_pi(C_rad - D_rad)); }

namespace {

constexpr double kPi = std::numbers::pi;

// Earth rate in the level frame of a body heading psi.
template <typename T>
Eigen::Matrix<T, 3, 1> level_earth_rate(const T& psi, double lat) {
  const double W = earth::kRate_radps * std::cos(lat);
  return {T(W) * cos(psi), T(-W) * sin(psi), T(-earth::kRate_radps * std::sin(lat))};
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
// [begin, end), relative to NED, starting from C_n_b0.
double integrate_turn(std::span<const ImuSample> s, size_t begin, size_t end, Eigen::Matrix3d C_n_b,
                      const Eigen::Vector3d& bias, double lat) {
  const Eigen::Vector3d w_ie_n = earth::earth_rate_n_radps(lat);
  double alpha = 0.0;
  for (size_t k = begin; k < end; ++k) {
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

struct StaticMeanResidual {
  Eigen::Vector3d omega_b, sigma;
  Eigen::Matrix3d C_b_l;
  double lat;
  bool after;  // heading psi + alpha
  template <typename T>
  bool operator()(const T* const x, const T* const bias, T* r) const {
    const T psi = after ? x[0] + x[1] : x[0];
    const Eigen::Matrix<T, 3, 1> model = C_b_l.cast<T>() * level_earth_rate(psi, lat);
    for (int i = 0; i < 3; ++i) r[i] = (model[i] + bias[i] - T(omega_b[i])) / T(sigma[i]);
    return true;
  }
};

struct TurnPrior {
  double B, sigma;
  template <typename T>
  bool operator()(const T* const x, T* r) const {
    r[0] = (x[1] - T(B)) / T(sigma);
    return true;
  }
};

}  // namespace

Result<RotationResult> rotation_method(std::span<const ImuSample> s, const RotationOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  Result<std::vector<Interval>> statics = detect_static(s, o.detection);
  if (!statics) return statics.error();
  const double lat = o.lat_rad;
  const double W = earth::kRate_radps * std::cos(lat);

  // The first pair of consecutive static periods with a real turn between them.
  RotationResult out;
  Period p1, p2;
  double B = 0.0;
  bool found = false;
  for (size_t k = 0; k + 1 < statics->size() && !found; ++k) {
    const Interval& a = (*statics)[k];
    const Interval& b = (*statics)[k + 1];
    p1 = period_of(s.subspan(a.begin, a.size()));
    B = integrate_turn(s, a.end, b.begin, p1.C_l_b.transpose(), Eigen::Vector3d::Zero(), lat);
    if (std::abs(B) >= o.min_turn_rad) {
      out.before = a;
      out.after = b;
      p2 = period_of(s.subspan(b.begin, b.size()));
      found = true;
    }
  }
  if (!found) {
    return Error::bad_input("no turn found: the rotation method needs a static record (2-3 min), a turn of at least " +
                            std::to_string(units::rad_to_deg(o.min_turn_rad)) +
                            " deg (90 deg or more is best) about the vertical, and a second static record; found " +
                            std::to_string(statics->size()) + " static interval(s)");
  }

  // Closed form, iterated for the tilt compensation.
  const Eigen::Matrix3d C_b_l1 = p1.C_l_b.transpose(), C_b_l2 = p2.C_l_b.transpose();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  double psi = 0.0, alpha = B, psi_C = 0.0, psi_D = 0.0, z_change = 0.0;
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();
  for (int it = 0; it < 4; ++it) {
    const Eigen::Vector3d u1 = level_earth_rate(psi, lat), u2 = level_earth_rate(psi + alpha, lat);
    const Eigen::Vector3d w1 = p1.gyro.mean - (C_b_l1 - I) * u1;
    const Eigen::Vector3d w2 = p2.gyro.mean - (C_b_l2 - I) * u2;
    const double a = (w2.x() - w1.x()) / W, b = (w2.y() - w1.y()) / W;
    const double h = std::asin(std::min(1.0, 0.5 * std::hypot(a, b)));
    B = integrate_turn(s, out.before.end, out.after.begin, rot_z(psi) * p1.C_l_b, bias, lat);
    double best = 0.0, dist = INFINITY;
    for (double cand : {2 * h, -2 * h, 2 * kPi - 2 * h, -(2 * kPi - 2 * h)}) {
      const double c = nearest_turn(cand, B);
      if (std::abs(c - B) < dist) dist = std::abs(c - B), best = c;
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
    const double sB = 2.0 * std::sin(0.5 * B);
    const double cx = std::asin(std::clamp(-a / sB, -1.0, 1.0)), cy = std::acos(std::clamp(-b / sB, -1.0, 1.0));
    double gap = INFINITY;
    for (double px : {cx, kPi - cx}) {
      for (double py : {cy, -cy}) {
        if (std::abs(wrap_pi(px - py)) < gap)
          gap = std::abs(wrap_pi(px - py)), psi_C = px - 0.5 * B, psi_D = py - 0.5 * B;
      }
    }
    z_change = w2.z() - w1.z();
    bias = 0.5 * ((w1 - level_earth_rate(psi, lat)) + (w2 - level_earth_rate(psi + alpha, lat)));
  }
  out.closed_form.azimuth_rad = wrap_two_pi(psi);
  out.closed_form.rotation_rad = alpha;
  out.closed_form.gyro_bias_radps = bias;
  out.checks.A_rad = alpha;
  out.checks.B_rad = B;
  out.checks.C_rad = wrap_two_pi(psi_C);
  out.checks.D_rad = wrap_two_pi(psi_D);
  out.checks.threshold_rad = o.check_threshold_rad;
  out.checks.rotation_ok = out.checks.rotation_gap_rad() < o.check_threshold_rad;
  out.checks.azimuth_ok = out.checks.azimuth_gap_rad() < o.check_threshold_rad;
  out.checks.z_change_radps = z_change;
  out.checks.sigma_z_change_radps = std::hypot(p1.gyro.sigma_mean.z(), p2.gyro.sigma_mean.z());
  // 3 sigma, and never tighter than 0.001 deg/h (the second-order tilt terms
  // the compensation leaves).
  out.checks.z_ok = std::abs(z_change) < std::max(3.0 * out.checks.sigma_z_change_radps, 4.8e-9);
  out.roll_before_rad = p1.level.roll_rad;
  out.pitch_before_rad = p1.level.pitch_rad;
  out.roll_after_rad = p2.level.roll_rad;
  out.pitch_after_rad = p2.level.pitch_rad;

  // Least squares, started from the closed form.
  const auto floor3 = [](const Eigen::Vector3d& v) { return v.cwiseMax(1e-15); };
  double x[2] = {psi, B};
  double b3[3] = {bias.x(), bias.y(), bias.z()};
  const size_t n_turn = out.after.begin - out.before.end;
  const double dt = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
  const double T_turn = static_cast<double>(n_turn) * dt;
  const double N_est = 0.5 * (p1.gyro.std.z() + p2.gyro.std.z()) * std::sqrt(dt);  // white part, rad/sqrt(s)
  ceres::Covariance::Options cov_options;
  Eigen::Matrix<double, 5, 5> cov = Eigen::Matrix<double, 5, 5>::Zero();  // diagonal used
  for (int pass = 0; pass < 2; ++pass) {
    if (pass == 1) {
      B = integrate_turn(s, out.before.end, out.after.begin, rot_z(x[0]) * p1.C_l_b,
                         Eigen::Vector3d(b3[0], b3[1], b3[2]), lat);
    }
    const double sigma_B = std::sqrt(N_est * N_est * T_turn + std::pow(p1.gyro.sigma_mean.z() * T_turn, 2) +
                                     std::pow(o.scale_factor_sigma * B, 2) + 1e-18);
    ceres::Problem problem;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<StaticMeanResidual, 3, 2, 3>(
                                 new StaticMeanResidual{p1.gyro.mean, floor3(p1.gyro.sigma_mean), C_b_l1, lat, false}),
                             nullptr, x, b3);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<StaticMeanResidual, 3, 2, 3>(
                                 new StaticMeanResidual{p2.gyro.mean, floor3(p2.gyro.sigma_mean), C_b_l2, lat, true}),
                             nullptr, x, b3);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<TurnPrior, 1, 2>(new TurnPrior{B, sigma_B}), nullptr, x);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.function_tolerance = 1e-14;
    so.parameter_tolerance = 1e-14;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    if (!summary.IsSolutionUsable()) return Error::bad_input("rotation least squares failed: " + summary.message);
    ceres::Covariance covariance(cov_options);
    std::vector<std::pair<const double*, const double*>> blocks = {{x, x}, {b3, b3}};
    if (!covariance.Compute(blocks, &problem)) return Error::bad_input("rotation least squares: singular covariance");
    double cxx[4], cbb[9];
    covariance.GetCovarianceBlock(x, x, cxx);
    covariance.GetCovarianceBlock(b3, b3, cbb);
    cov(0, 0) = cxx[0];
    cov(1, 1) = cxx[3];
    for (int i = 0; i < 3; ++i) cov(2 + i, 2 + i) = cbb[4 * i];
  }
  RotationEstimate& ls = out.least_squares;
  ls.azimuth_rad = wrap_two_pi(x[0]);
  ls.rotation_rad = x[1];
  ls.gyro_bias_radps = Eigen::Vector3d(b3[0], b3[1], b3[2]);
  ls.sigma_azimuth_rad = std::sqrt(cov(0, 0));
  ls.sigma_rotation_rad = std::sqrt(cov(1, 1));
  ls.sigma_gyro_bias_radps = Eigen::Vector3d(std::sqrt(cov(2, 2)), std::sqrt(cov(3, 3)), std::sqrt(cov(4, 4)));
  out.azimuth_floor_rad =
      N_est * std::sqrt(1.0 / p1.duration_s + 1.0 / p2.duration_s) / (2.0 * std::abs(std::sin(0.5 * x[1])) * W);
  return out;
}

}  // namespace ratebench::estimation
