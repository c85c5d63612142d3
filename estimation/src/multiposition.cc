#include "ratebench/estimation/multiposition.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <limits>
#include <map>

#include "ratebench/core/attitude.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/statistics.h"

namespace ratebench::estimation {

bool MultiposOptions::IsValid(std::string* why) const {
  if (!(g_mps2 > 9.0 && g_mps2 < 10.5)) {
    if (why) *why = "gravity must be about 9.8 m/s^2";
    return false;
  }
  return detection.IsValid(why);
}

namespace {

// Lower-triangular accelerometer matrix from its 6 parameters.
template <typename T>
Eigen::Matrix<T, 3, 3> lower(const T* t) {
  Eigen::Matrix<T, 3, 3> m;
  m << t[0], T(0), T(0), t[1], t[2], T(0), t[3], t[4], t[5];
  return m;
}

struct NormResidual {
  Eigen::Vector3d y;
  double g;
  template <typename T>
  bool operator()(const T* const b, const T* const t, T* r) const {
    const Eigen::Matrix<T, 3, 1> c = lower(t) * (y.cast<T>() - Eigen::Map<const Eigen::Matrix<T, 3, 1>>(b));
    r[0] = c.norm() - T(g);
    return true;
  }
};

// The attitude of static interval i (navigation NED -> body), a nuisance
// parameter of the gyro fit: d (3, in the local basis e1, e2, up0 of body
// axes) rotates the starting attitude, so a body vector v0 of the start is
// Exp(basis d) v0 now. Component 2 (about up) is the heading; it is held at 0
// without a latitude (nothing then fixes it).
struct StaticAttitude {
  Eigen::Matrix3d basis;        // columns e1, e2, up0 (body axes)
  Eigen::Vector3d up0, omega0;  // start: body up, body earth rate (rad/s)
  template <typename T>
  Eigen::Matrix<T, 3, 1> rotate(const T* d, const Eigen::Vector3d& v) const {
    T aa[3], p[3] = {T(v[0]), T(v[1]), T(v[2])}, out[3];
    for (int i = 0; i < 3; ++i) aa[i] = T(basis(i, 0)) * d[0] + T(basis(i, 1)) * d[1] + T(basis(i, 2)) * d[2];
    ceres::AngleAxisRotatePoint(aa, p, out);
    return Eigen::Matrix<T, 3, 1>(out[0], out[1], out[2]);
  }
};

// The accelerometers' calibrated gravity direction of a static interval
// against its attitude's up (2 independent components; the third is second
// order), weighted by the direction noise of the mean. The direction is
// computed from the accelerometer calibration (held constant in the gyro
// solve), so that the Jacobian carries its errors into the gyro covariance.
struct UpResidual {
  const StaticAttitude* att;
  Eigen::Vector3d y_a;  // raw accelerometer mean
  double weight;
  template <typename T>
  bool operator()(const T* const d, const T* const ba, const T* const ta, T* r) const {
    const Eigen::Matrix<T, 3, 1> u = att->rotate(d, att->up0);
    const Eigen::Matrix<T, 3, 1> c = lower(ta) * (y_a.cast<T>() - Eigen::Map<const Eigen::Matrix<T, 3, 1>>(ba));
    const Eigen::Matrix<T, 3, 1> up_measured = c / c.norm();
    for (int i = 0; i < 3; ++i) r[i] = T(weight) * (u[i] - up_measured[i]);
    return true;
  }
};

// At rest the corrected gyro reads the earth rate in body axes:
// C_n^b omega_ie^n = Omega cos L north_b + Omega sin L up_b (3 components,
// weighted by the noise of the interval's mean). The heading is the
// attitude's, so the whole vector is compared, not only |omega| and its
// vertical part (which would weigh the vertical error twice).
struct EarthRateResidual {
  const StaticAttitude* att;
  Eigen::Vector3d w;  // raw gyro mean
  double weight;
  template <typename T>
  bool operator()(const T* const Tg, const T* const bg, const T* const d, T* r) const {
    const Eigen::Map<const Eigen::Matrix<T, 3, 3, Eigen::RowMajor>> M(Tg);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> b(bg);
    const Eigen::Matrix<T, 3, 1> c = M * (w.cast<T>() - b);
    const Eigen::Matrix<T, 3, 1> e = att->rotate(d, att->omega0);
    for (int i = 0; i < 3; ++i) r[i] = T(weight) * (c[i] - e[i]);
    return true;
  }
};

// The corrected gyro, integrated over a motion, carries the start's gravity
// direction onto the end's. The gyros sense the rotation in inertial space,
// while gravity is fixed to the earth, which turns by omega_ie T during the
// motion: up at the end, in the start's body axes, is Rot(omega_ie^b0 T)
// up_start, exactly (Omega T reaches 2e-3 rad for slow moves: the first-order
// form leaves (Omega T)^2 / 2, above a navigation gyro's noise over 20 s).
// omega_ie^b0 is the start attitude's earth rate (the model's, not the noisy
// reading: the reading's noise is the earth-rate residual's).
//
// The rotation over the motion is integrated in doubles with its derivative
// carried along (an 18-wide Jet through every sample was the fit's whole
// cost): with phi_k = M (w_k - b) dt_k and R = Exp(phi_0) ... Exp(phi_N-1),
// R(p + dp) = R(p) Exp(J dp), where J follows
//   J_{k+1} = Exp(phi_k)^T J_k + Jr(phi_k) dphi_k/dp   (Jr: SO(3)'s right Jacobian),
// the exact derivative of the same product.
class MotionResidual : public ceres::SizedCostFunction<3, 9, 3, 3, 3> {
 public:
  std::vector<Eigen::Vector3d> w;  // raw gyro
  std::vector<double> dt;
  const StaticAttitude* start;
  const StaticAttitude* end;
  double weight;
  double T_motion_s = 0.0;
  bool with_earth = false;

  MotionResidual(const StaticAttitude* s, const StaticAttitude* e) : start(s), end(e), weight(1.0) {}

  bool Evaluate(double const* const* x, double* r, double** jac) const override {
    Eigen::Quaterniond q;  // body(start) <- body(end)
    Eigen::Matrix<double, 3, 12> J;
    integrate(x[0], x[1], &q, jac && (jac[0] || jac[1]) ? &J : nullptr);
    using Jet3 = ceres::Jet<double, 3>;
    Jet3 d0[3], d1[3];
    for (int i = 0; i < 3; ++i) {
      d0[i] = Jet3(x[2][i], i);
      d1[i] = Jet3(x[3][i], i);
    }
    const Eigen::Matrix<Jet3, 3, 1> up0 = start_up(d0), up1 = end->rotate(d1, end->up0);
    const Eigen::Matrix3d Rt = q.conjugate().toRotationMatrix();
    Eigen::Vector3d up0_a, pred;
    Eigen::Matrix3d dup0, dup1;
    for (int i = 0; i < 3; ++i) {
      up0_a[i] = up0[i].a;
      dup0.row(i) = up0[i].v.transpose();
      dup1.row(i) = up1[i].v.transpose();
    }
    pred = Rt * up0_a;
    for (int i = 0; i < 3; ++i) r[i] = weight * (pred[i] - up1[i].a);
    if (!jac) return true;
    using Rows3 = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>;
    // pred(p + dp) = Exp(-J dp) pred = pred + [pred]x J dp.
    const Eigen::Matrix<double, 3, 12> dp = weight * skew(pred) * J;
    if (jac[0]) Eigen::Map<Rows3>(jac[0], 3, 9) = dp.leftCols<9>();
    if (jac[1]) Eigen::Map<Rows3>(jac[1], 3, 3) = dp.rightCols<3>();
    if (jac[2]) Eigen::Map<Rows3>(jac[2], 3, 3) = weight * Rt * dup0;
    if (jac[3]) Eigen::Map<Rows3>(jac[3], 3, 3) = -weight * dup1;
    return true;
  }

 private:
  // The start's up, carried by the earth's turn during the motion.
  template <typename T>
  Eigen::Matrix<T, 3, 1> start_up(const T* d0) const {
    Eigen::Matrix<T, 3, 1> up0 = start->rotate(d0, start->up0);
    if (!with_earth) return up0;
    const Eigen::Matrix<T, 3, 1> turn = T(T_motion_s) * start->rotate(d0, start->omega0);
    T out[3];
    ceres::AngleAxisRotatePoint(turn.data(), up0.data(), out);
    return Eigen::Matrix<T, 3, 1>(out[0], out[1], out[2]);
  }

  void integrate(const double* Tg, const double* bg, Eigen::Quaterniond* q, Eigen::Matrix<double, 3, 12>* J) const {
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> M(Tg);
    const Eigen::Map<const Eigen::Vector3d> b(bg);
    q->setIdentity();
    if (J) J->setZero();
    Eigen::Matrix<double, 3, 12> dphi = Eigen::Matrix<double, 3, 12>::Zero();
    for (size_t k = 0; k < w.size(); ++k) {
      const Eigen::Vector3d u = (w[k] - b) * dt[k];
      const Eigen::Vector3d phi = M * u;
      // A sample turns a few mrad at most: below 0.01 rad the series are
      // exact in doubles (the next terms are below 1e-20) and spare sin, cos.
      const double a2 = phi.squaredNorm(), a = std::sqrt(a2), small = a < 0.01;
      const double h2 = a2 / 4.0;  // the half angle, squared
      const double ch = small ? 1.0 - h2 / 2.0 + h2 * h2 / 24.0 - h2 * h2 * h2 / 720.0 : std::cos(a / 2.0);
      const double sh = small ? 0.5 * (1.0 - h2 / 6.0 + h2 * h2 / 120.0 - h2 * h2 * h2 / 5040.0)  // sin(a/2) / a
                              : std::sin(a / 2.0) / a;
      const Eigen::Quaterniond step(ch, sh * phi.x(), sh * phi.y(), sh * phi.z());
      *q = *q * step;
      if (!J) continue;
      const Eigen::Matrix3d K = skew(phi);
      // Jr = I - (1 - cos a) / a^2 [phi]x + (a - sin a) / a^3 [phi]x^2.
      const double c1 = small ? 0.5 - a2 / 24.0 + a2 * a2 / 720.0 - a2 * a2 * a2 / 40320.0 : (1.0 - std::cos(a)) / a2;
      const double c2 =
          small ? 1.0 / 6.0 - a2 / 120.0 + a2 * a2 / 5040.0 - a2 * a2 * a2 / 362880.0 : (a - std::sin(a)) / (a2 * a);
      const Eigen::Matrix3d Jr = Eigen::Matrix3d::Identity() - c1 * K + c2 * K * K;
      for (int i = 0; i < 3; ++i) dphi.block<1, 3>(i, 3 * i) = u.transpose();  // dphi_i / dM_ij = u_j
      dphi.rightCols<3>() = -dt[k] * M;
      *J = step.toRotationMatrix().transpose() * *J + Jr * dphi;
    }
    q->normalize();
  }
};

// Sphere fit |y - c|^2 = rho^2, linear in (c, rho^2 - |c|^2).
void sphere_fit(const std::vector<Eigen::Vector3d>& y, Eigen::Vector3d& center, double& radius) {
  Eigen::MatrixXd A(static_cast<Eigen::Index>(y.size()), 4);
  Eigen::VectorXd rhs(static_cast<Eigen::Index>(y.size()));
  for (size_t i = 0; i < y.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    A.row(r) << 2 * y[i].x(), 2 * y[i].y(), 2 * y[i].z(), 1.0;
    rhs[r] = y[i].squaredNorm();
  }
  const Eigen::Vector4d x = A.colPivHouseholderQr().solve(rhs);
  center = x.head<3>();
  radius = std::sqrt(std::max(1e-300, x[3] + center.squaredNorm()));
}

// Residual variance factor s^2 = sum r^2 / (m - p), at least 1e-300.
// Sum of squares over the degrees of freedom; NaN (undetermined) when the
// residuals do not outnumber the parameters.
double residual_variance(const std::vector<double>& r, size_t params) {
  if (r.size() <= params) return std::numeric_limits<double>::quiet_NaN();
  double ss = 0.0;
  for (double v : r) ss += v * v;
  return std::max(1e-300, ss / static_cast<double>(r.size() - params));
}

void finish_rms(TriadCalibration& c) {
  double ss = 0.0;
  for (double v : c.residuals) ss += v * v;
  c.rms_residual = c.residuals.empty() ? 0.0 : std::sqrt(ss / static_cast<double>(c.residuals.size()));
}

}  // namespace

Result<MultiposResult> multipos_orientation_free(std::span<const ImuSample> s, const MultiposOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  Result<std::vector<Interval>> statics = detect_static(s, o.detection);
  if (!statics) return statics.error();
  MultiposResult out;
  out.statics = *statics;
  const size_t n = statics->size();
  if (n < 10) {
    return Error::bad_input("too few static intervals for the gravity-norm calibration: found " + std::to_string(n) +
                            ", need at least 10 (12 or more recommended); hold the IMU still for 5 s or more in each "
                            "of 12+ different orientations, with a rest of 10 s at the start");
  }
  std::vector<Eigen::Vector3d> ya, yg;
  std::vector<TriadMean> gm, am;
  for (const Interval& iv : *statics) {
    am.push_back(triad_mean(s.subspan(iv.begin, iv.size()), false));
    ya.push_back(am.back().mean);
    gm.push_back(triad_mean(s.subspan(iv.begin, iv.size()), true));
    yg.push_back(gm.back().mean);
  }

  // Accelerometers: sphere-fit start, then the norm least squares.
  Eigen::Vector3d c0;
  double radius = 0.0;
  sphere_fit(ya, c0, radius);
  if (!(radius > 0.0) || !std::isfinite(radius)) return Error::bad_input("accelerometer readings do not span a sphere");
  double b[3] = {c0.x(), c0.y(), c0.z()};
  const double k0 = o.g_mps2 / radius;
  double t[6] = {k0, 0.0, k0, 0.0, 0.0, k0};
  ceres::Problem pa;
  for (const auto& y : ya) {
    pa.AddResidualBlock(new ceres::AutoDiffCostFunction<NormResidual, 1, 3, 6>(new NormResidual{y, o.g_mps2}), nullptr,
                        b, t);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-15;
  so.parameter_tolerance = 1e-15;
  so.gradient_tolerance = 1e-15;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &pa, &sum);
  if (!sum.IsSolutionUsable()) return Error::bad_input("accelerometer fit failed: " + sum.message);
  TriadCalibration& A = out.accel;
  // (J^T J)^-1 of the norm fit over (b, t) and its residual variance: the
  // accelerometer calibration's covariance, carried into the gyros' below.
  Eigen::Matrix<double, 9, 9> accel_cov;
  double accel_s2 = std::numeric_limits<double>::quiet_NaN();
  A.bias = Eigen::Vector3d(b[0], b[1], b[2]);
  A.matrix = lower(t);
  for (const auto& y : ya) A.residuals.push_back(A.apply(y).norm() - o.g_mps2);
  {
    ceres::Covariance::Options co;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{b, b}, {b, t}, {t, t}};
    if (!cov.Compute(blocks, &pa)) {
      return Error::bad_input(
          "the static orientations do not determine the accelerometer calibration (covariance is "
          "singular): record more varied orientations, each axis up and down");
    }
    const double s2 = residual_variance(A.residuals, 9);  // NaN: sigmas undetermined, said below
    out.accel_dof = static_cast<int>(n) - 9;
    if (!std::isfinite(s2)) out.notes.push_back("accelerometer sigmas undetermined: no degree of freedom is left");
    double cb[9], cbt[18], ct[36];
    cov.GetCovarianceBlock(b, b, cb);
    cov.GetCovarianceBlock(b, t, cbt);
    cov.GetCovarianceBlock(t, t, ct);
    accel_s2 = s2;
    accel_cov.topLeftCorner<3, 3>() = Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(cb);
    accel_cov.topRightCorner<3, 6>() = Eigen::Map<Eigen::Matrix<double, 3, 6, Eigen::RowMajor>>(cbt);
    accel_cov.bottomLeftCorner<6, 3>() = accel_cov.topRightCorner<3, 6>().transpose();
    accel_cov.bottomRightCorner<6, 6>() = Eigen::Map<Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>(ct);
    for (int i = 0; i < 3; ++i) A.sigma_bias[i] = std::sqrt(s2 * cb[4 * i]);
    const int idx[6][2] = {{0, 0}, {1, 0}, {1, 1}, {2, 0}, {2, 1}, {2, 2}};
    for (int k = 0; k < 6; ++k) A.sigma_matrix(idx[k][0], idx[k][1]) = std::sqrt(s2 * ct[7 * k]);
  }
  A.fitted = true;
  finish_rms(A);

  if (!o.fit_gyro) return out;
  // Gyros: gravity directions carried across the motions, the earth rate at
  // rest, and the attitude of every static interval as a nuisance parameter
  // (its up tied to the accelerometers' direction, its heading to the earth
  // rate): the likelihood of the gyro data and the accelerometers'
  // directions given the accelerometer calibration. The weights are the
  // noise's own, from the statics:
  //   gyro white noise N (rad/sqrt(s), nominal unit): the mean per-axis
  //     sample std times sqrt(dt); a static mean's sigma N / sqrt(count dt);
  //     a motion's N sqrt(T) (without latitude + Omega T, the unmodelled turn);
  //   accelerometer noise sigma_f (m/s^2, corrected): the mean per-axis std
  //     times the matrix's mean diagonal; a direction's sigma_f / (g sqrt(count)).
  const double dt_mean = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
  const double k_nominal = 1.0 / o.detection.gyro_raw_per_radps;
  double N = 0.0, sigma_f = 0.0;
  for (size_t i = 0; i < n; ++i) {
    N += k_nominal * gm[i].std.mean() * std::sqrt(dt_mean);
    sigma_f += am[i].std.mean() * A.matrix.diagonal().mean();
  }
  // Floored so that noise-free (simulated) data keep finite, consistent weights.
  N = std::max(1e-9, N / static_cast<double>(n));
  sigma_f = std::max(1e-9, sigma_f / static_cast<double>(n));
  out.gyro_noise_radpsqrts = N;
  out.accel_noise_mps2 = sigma_f;
  // Start from the nominal unit (raw logs in deg/s or counts would otherwise
  // start tens of times off, and turn angles wrap).
  double Tg[9] = {k_nominal, 0, 0, 0, k_nominal, 0, 0, 0, k_nominal};
  Eigen::Vector3d bg0 = Eigen::Vector3d::Zero();
  for (const auto& y : yg) bg0 += y;
  bg0 /= static_cast<double>(yg.size());
  const double Omega = earth::kRate_radps;
  const double sinL = o.lat_rad ? std::sin(*o.lat_rad) : 0.0, cosL = o.lat_rad ? std::cos(*o.lat_rad) : 0.0;
  std::vector<Eigen::Vector3d> up;
  for (const auto& y : ya) up.push_back(A.apply(y).normalized());
  if (o.lat_rad) {
    // The bias from the vertical components alone (u_i . (k y_i - b') =
    // Omega sin L, linear), so that a bias far above the earth rate (MEMS)
    // leaves the headings' start right.
    Eigen::MatrixXd H(static_cast<Eigen::Index>(n), 3);
    Eigen::VectorXd z(static_cast<Eigen::Index>(n));
    for (size_t i = 0; i < n; ++i) {
      H.row(static_cast<Eigen::Index>(i)) = up[i].transpose();
      z[static_cast<Eigen::Index>(i)] = up[i].dot(k_nominal * yg[i]) - Omega * sinL;
    }
    bg0 = H.colPivHouseholderQr().solve(z) / k_nominal;
  }
  double bg[3] = {bg0.x(), bg0.y(), bg0.z()};
  std::vector<StaticAttitude> att(n);
  std::vector<std::array<double, 3>> d(n, {0.0, 0.0, 0.0});
  for (size_t i = 0; i < n; ++i) {
    StaticAttitude& a = att[i];
    a.up0 = up[i];
    // North from the horizontal part of the reading (with a latitude), else any horizontal axis.
    Eigen::Vector3d h = k_nominal * (yg[i] - bg0);
    h -= h.dot(up[i]) * up[i];
    if (!o.lat_rad || h.norm() < 1e-3 * Omega) {
      Eigen::Index ax = 0;
      up[i].cwiseAbs().minCoeff(&ax);
      h = Eigen::Vector3d::Unit(ax).cross(up[i]);
    }
    const Eigen::Vector3d e1 = h.normalized();
    a.basis.col(0) = e1;
    a.basis.col(1) = up[i].cross(e1);
    a.basis.col(2) = up[i];
    a.omega0 = Omega * (cosL * e1 + sinL * up[i]);
  }
  ceres::Problem pg;
  std::vector<const MotionResidual*> motions;  // owned by pg
  for (size_t i = 0; i + 1 < n; ++i) {
    const size_t b0 = (*statics)[i].end, e0 = (*statics)[i + 1].begin;
    if (e0 <= b0) continue;
    auto* r = new MotionResidual(&att[i], &att[i + 1]);
    double T_motion = 0.0;
    for (size_t k = b0; k < e0; ++k) {
      r->w.push_back(s[k].omega_b_radps);
      r->dt.push_back(s[k].t_s - s[k - 1].t_s);
      T_motion += r->dt.back();
    }
    r->T_motion_s = T_motion;
    r->with_earth = o.lat_rad.has_value();
    // Error budget of one motion: the gyro noise integrated over it; without
    // a latitude the earth's turn too, which is then not modelled.
    r->weight = 1.0 / (r->with_earth ? N * std::sqrt(T_motion) : N * std::sqrt(T_motion) + Omega * T_motion);
    pg.AddResidualBlock(r, nullptr, Tg, bg, d[i].data(), d[i + 1].data());
    motions.push_back(r);
    ++out.motions_used;
  }
  if (out.motions_used < 3) {
    out.notes.push_back("gyro not fitted: fewer than 3 motions between static intervals");
    return out;
  }
  for (size_t i = 0; i < n; ++i) {
    const double count = static_cast<double>((*statics)[i].size());
    if (!pg.HasParameterBlock(d[i].data())) pg.AddParameterBlock(d[i].data(), 3);
    pg.AddResidualBlock(new ceres::AutoDiffCostFunction<UpResidual, 3, 3, 3, 6>(
                            new UpResidual{&att[i], ya[i], o.g_mps2 * std::sqrt(count) / sigma_f}),
                        nullptr, d[i].data(), b, t);
    if (o.lat_rad) {
      pg.AddResidualBlock(new ceres::AutoDiffCostFunction<EarthRateResidual, 3, 9, 3, 3>(
                              new EarthRateResidual{&att[i], yg[i], std::sqrt(count * dt_mean) / N}),
                          nullptr, Tg, bg, d[i].data());
    } else {
      pg.SetManifold(d[i].data(), new ceres::SubsetManifold(3, {2}));  // no heading without the earth rate
    }
  }
  // The accelerometer calibration is given (its errors enter the covariance).
  pg.SetParameterBlockConstant(b);
  pg.SetParameterBlockConstant(t);
  if (!o.lat_rad) {
    pg.SetParameterBlockConstant(bg);
    out.notes.push_back(
        "gyro bias is the mean of the static intervals, its sigma undetermined (no latitude given: "
        "the earth rate, up to " +
        std::to_string(units::radps_to_degph(Omega)) + " deg/h, is not separated)");
  }
  ceres::Solve(so, &pg, &sum);
  if (!sum.IsSolutionUsable()) return Error::bad_input("gyro fit failed: " + sum.message);
  TriadCalibration& G = out.gyro;
  G.bias = Eigen::Vector3d(bg[0], bg[1], bg[2]);
  G.matrix = Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(Tg);
  // Degrees of freedom: a motion's residual and an up residual compare two
  // unit vectors (2 independent components of 3), an earth-rate residual has
  // 3; the parameters are 12 (9 with the bias fixed) and 3 per static
  // attitude (2 without a latitude): 2 motions + 2 n - 12 (2 motions - 9).
  const double dof = 2.0 * static_cast<double>(motions.size()) + (o.lat_rad ? 2.0 * static_cast<double>(n) : 0.0) -
                     (o.lat_rad ? 12.0 : 9.0);
  out.gyro_dof = static_cast<int>(dof);
  {
    // The covariance from the Jacobian at the optimum, over x = (matrix,
    // bias, attitudes) and a = the accelerometer calibration (b, t), held
    // constant in the solve: H = Jx^T Jx, and to first order the solution
    // moves by dx/da = -H^-1 Jx^T Ja when a does, so
    //   Cov(x) = s2 H^-1 + (dx/da) Cov(a) (dx/da)^T.
    // The second term is the accelerometers' frame and scale errors seen
    // through the up directions: the gyros are calibrated into the body
    // frame the accelerometer convention defines, and the accelerometer
    // calibration's own errors are part of the gyros'.
    pg.SetParameterBlockVariable(b);
    pg.SetParameterBlockVariable(t);
    ceres::Problem::EvaluateOptions eo;
    eo.parameter_blocks = {Tg};
    if (o.lat_rad) eo.parameter_blocks.push_back(bg);
    for (auto& di : d) eo.parameter_blocks.push_back(di.data());
    eo.parameter_blocks.push_back(b);
    eo.parameter_blocks.push_back(t);
    double cost = 0.0;
    std::vector<double> res;
    ceres::CRSMatrix crs;
    pg.Evaluate(eo, &cost, &res, nullptr, &crs);
    double ss = 0.0;
    for (double v : res) ss += v * v;
    out.gyro_chi2 = ss;
    const int nx = crs.num_cols - 9, ng = o.lat_rad ? 12 : 9;
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
    for (int row = 0; row < crs.num_rows; ++row)
      for (int q = crs.rows[row]; q < crs.rows[row + 1]; ++q) J(row, crs.cols[q]) = crs.values[q];
    const Eigen::MatrixXd Jx = J.leftCols(nx), Ja = J.rightCols(9);
    // Equilibrated (unit diagonal) so that the condition number compares
    // directions, not the parameters' units.
    const Eigen::MatrixXd H = Jx.transpose() * Jx;
    const Eigen::VectorXd scale = H.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(scale.asDiagonal() * H * scale.asDiagonal());
    // Undetermined until shown otherwise (never 0): no latitude leaves the
    // bias unfitted, a singular covariance leaves every sigma open.
    G.sigma_bias.setConstant(std::numeric_limits<double>::quiet_NaN());
    G.sigma_matrix.setConstant(std::numeric_limits<double>::quiet_NaN());
    const Eigen::VectorXd lambda = es.eigenvalues();
    if (es.info() == Eigen::Success && lambda.minCoeff() > 1e-12 * lambda.maxCoeff()) {
      const Eigen::MatrixXd Hinv =
          scale.asDiagonal() *
          (es.eigenvectors() * lambda.cwiseInverse().asDiagonal() * es.eigenvectors().transpose()) * scale.asDiagonal();
      // The accelerometers' covariance: their noise (a norm residual's,
      // sigma_f^2 / count) unless the scatter is wider.
      double s2a_noise = 0.0;
      for (size_t i = 0; i < n; ++i) s2a_noise += sigma_f * sigma_f / static_cast<double>((*statics)[i].size());
      s2a_noise /= static_cast<double>(n);
      const double s2a = std::isfinite(accel_s2) ? std::max(accel_s2, s2a_noise) : s2a_noise;
      const Eigen::MatrixXd Ca = s2a * accel_cov;
      // The accelerometer calibration's errors da (held constant here) move
      // the up directions of every interval together, so they leave part of
      // chi^2 as well: at the optimum the weighted residual is
      // (I - P)(e + Ja da), P = Jx H^-1 Jx^T, whose expected square is
      // dof + tr(Mr Ca Mr^T), Mr = (I - P) Ja. That part is the second
      // covariance term below; widening s2 H^-1 by it too counted the same
      // errors twice (the tactical unit's bias sigmas were 20 % wide).
      const Eigen::MatrixXd Mr = Ja - Jx * (Hinv * (Jx.transpose() * Ja));
      out.gyro_chi2_accel = (Mr * Ca).cwiseProduct(Mr).sum();
      // The weights are the gyro noise's own: only scatter beyond both that
      // noise and the accelerometers' share widens them.
      const double rv = dof > 0.0 ? (ss - out.gyro_chi2_accel) / dof : std::numeric_limits<double>::quiet_NaN();
      const double s2 = std::isfinite(rv) ? std::max(1.0, rv) : 1.0;
      out.gyro_variance_factor = s2;
      const Eigen::MatrixXd dxda = -(Hinv.topRows(ng) * (Jx.transpose() * Ja));
      const Eigen::MatrixXd C = s2 * Hinv.topLeftCorner(ng, ng) + dxda * Ca * dxda.transpose();
      for (int k = 0; k < 9; ++k) G.sigma_matrix(k / 3, k % 3) = std::sqrt(C(k, k));
      if (o.lat_rad)
        for (int i = 0; i < 3; ++i) G.sigma_bias[i] = std::sqrt(C(9 + i, 9 + i));
    } else {
      out.notes.push_back(
          "gyro sigmas undetermined: the covariance is singular (the motions do not turn about all three axes)");
    }
    pg.SetParameterBlockConstant(b);
    pg.SetParameterBlockConstant(t);
  }
  // Residuals in physical units (rad), not weighted.
  G.residuals.clear();
  for (size_t j = 0; j < motions.size(); ++j) {
    const MotionResidual* m = motions[j];
    const size_t i = static_cast<size_t>(m->start - att.data());
    double r[3];
    const double* x[4] = {Tg, bg, d[i].data(), d[i + 1].data()};
    m->Evaluate(x, r, nullptr);
    for (double v : r) G.residuals.push_back(v / m->weight);
  }
  G.fitted = true;
  finish_rms(G);
  return out;
}
}  // namespace ratebench::estimation
