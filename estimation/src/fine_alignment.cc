#include "ratebench/estimation/fine_alignment.h"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "ratebench/core/earth.h"
#include "ratebench/estimation/coarse_alignment.h"
#include "ratebench/estimation/correlated_smoother.h"

namespace ratebench::estimation {

bool FineAlignmentOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(std::abs(lat_rad) < 1.4)) return fail("fine alignment needs |latitude| < 80 deg");
  if (!(g_mps2 > 9.0 && g_mps2 < 10.5)) return fail("gravity must be about 9.8 m/s^2");
  if (!(step_s > 0.0 && coarse_s > 0.0 && leveling_s >= 0.0)) return fail("step and coarse period must be positive");
  if (gyro_arw_radpsqrts < 0.0 || accel_vrw_mpspsqrts < 0.0) return fail("noise densities must not be negative");
  if (!(gyro_bias_sigma_radps >= 0.0 && accel_bias_sigma_mps2 >= 0.0 && gyro_gm_sigma_radps >= 0.0 &&
        accel_gm_sigma_mps2 >= 0.0 && gyro_gm_tau_s > 0.0 && accel_gm_tau_s > 0.0 && velocity_noise_mps > 0.0)) {
    return fail("priors must not be negative and time constants must be positive");
  }
  if (!(forgetting > 0.0 && forgetting < 1.0)) return fail("forgetting factor must lie in (0, 1)");
  if (!(disturbed_coarse_s > 0.0)) return fail("the disturbed-base coarse period must be positive");
  if (gyro_bias_given_radps && (!gyro_bias_given_radps->allFinite() || !gyro_bias_given_sigma_radps.allFinite() ||
                                !(gyro_bias_given_sigma_radps.minCoeff() >= 0.0))) {
    return fail("given gyro biases and their sigmas must be finite, sigmas not negative");
  }
  return true;
}

namespace {

// State layout.
constexpr int V = 0, E = 2, BA = 5, BG = 7, MA = 10, MG = 12;
constexpr int kMeas = 5;
using MeasVector = Eigen::Matrix<double, kMeas, 1>;
using MeasMatrix = Eigen::Matrix<double, kMeas, kMeas>;
using Gain = Eigen::Matrix<double, kAlignStates, kMeas>;
using Hmat = Eigen::Matrix<double, kMeas, kAlignStates>;

using Step = CorrelatedStep<kAlignStates, kMeas>;

template <int Rows>
Eigen::Matrix<double, Rows, Rows> symmetric(const Eigen::Matrix<double, Rows, Rows>& m) {
  return 0.5 * (m + m.transpose());
}

// Roll, pitch, yaw covariance of the true attitude (I + [eps x]) C.
Eigen::Matrix3d euler_covariance(const Eigen::Matrix3d& C, const Eigen::Matrix3d& P_eps) {
  const EulerZyx e0 = euler_from_dcm(C);
  Eigen::Matrix3d J;
  constexpr double d = 1e-7;
  for (int i = 0; i < 3; ++i) {
    const EulerZyx e = euler_from_dcm((Eigen::Matrix3d::Identity() + skew(d * Eigen::Vector3d::Unit(i))) * C);
    J(0, i) = wrap_pi(e.roll_rad - e0.roll_rad) / d;
    J(1, i) = wrap_pi(e.pitch_rad - e0.pitch_rad) / d;
    J(2, i) = wrap_pi(e.yaw_rad - e0.yaw_rad) / d;
  }
  const Eigen::Matrix3d c = J * P_eps * J.transpose();
  return symmetric(c);
}

Eigen::Vector3d sqrt_diag(const Eigen::Matrix3d& P) { return P.diagonal().cwiseMax(0.0).cwiseSqrt(); }

// The nominal corrected by an attitude error eps (true = (I + [eps x]) C):
// the tilt first, then the azimuth about the NED vertical. While
// gyrocompassing the azimuth correction of a step is large (1e-3 to 1e-2 rad)
// and the tilt correction (the step's gyro noise, 1e-5 rad) comes from the
// same rate innovation; composed as one rotation vector the azimuth turns the
// tilt correction by half of itself, and the product of the two, both
// proportional to the innovation, does not average out: the tilt drifted off
// the gravity direction by about K_psi N^2 / 2 a step (tactical, 150 s:
// 6 urad, 1.25 data-limited sigmas). A rotation about the vertical leaves the
// gravity direction as the tilt correction set it.
Eigen::Matrix3d apply_correction(const Eigen::Matrix3d& C, const Eigen::Vector3d& eps) {
  const Eigen::Vector3d tilt(eps.x(), eps.y(), 0.0);
  return rot_z(eps.z()) * orthonormalize((Eigen::Matrix3d::Identity() + skew(tilt)) * C);
}

EulerZyx corrected(const Eigen::Matrix3d& C, const Eigen::Vector3d& eps) {
  return euler_from_dcm(apply_correction(C, eps));
}

// White noise density from n-th differences: for white noise var(diff_n) =
// C(2n, n) sigma^2. First differences on a still base; on a swaying one the
// sway's own differences dominate the first ones (a 4 deg sway at 2 Hz
// sampled at 100 Hz changes the rate by 0.1 rad/s between samples), while
// each order shrinks them by 2 pi f dt and the noise only by about 2: the
// sixth differences leave the noise.
double white_density(std::span<const ImuSample> s, bool gyro, int order) {
  double sum = 0.0;
  size_t n = 0;
  std::vector<double> d(s.size());
  for (int axis = 0; axis < 3; ++axis) {
    for (size_t i = 0; i < s.size(); ++i) d[i] = gyro ? s[i].omega_b_radps[axis] : s[i].f_b_mps2[axis];
    size_t len = s.size();
    for (int r = 0; r < order && len > 1; ++r, --len) {
      for (size_t i = 0; i + 1 < len; ++i) d[i] = d[i + 1] - d[i];
    }
    for (size_t i = 0; i < len; ++i) sum += d[i] * d[i];
    n += len;
  }
  double c = 1.0;  // C(2 order, order)
  for (int i = 1; i <= order; ++i) c = c * (order + i) / i;
  const double dt = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
  return std::sqrt(sum / (c * static_cast<double>(std::max<size_t>(n, 1))) * dt);
}

// Variance of the mean over T of a first-order Gauss-Markov process (sigma, tau).
double gm_mean_variance(double sigma, double tau, double T) {
  const double r = tau / T;
  return 2.0 * sigma * sigma * r * (1.0 - r * (1.0 - std::exp(-1.0 / r)));
}

}  // namespace

const char* align_base_name(AlignBase b) {
  switch (b) {
    case AlignBase::kAuto:
      return "auto";
    case AlignBase::kStatic:
      return "static";
    case AlignBase::kDisturbed:
      return "disturbed";
  }
  return "?";
}

Eigen::Vector2d disturbance_ratio(std::span<const ImuSample> s) {
  if (s.size() < 3) return Eigen::Vector2d::Zero();
  Eigen::Matrix<double, 6, 1> mean = Eigen::Matrix<double, 6, 1>::Zero();
  const auto row = [&s](size_t k) {
    Eigen::Matrix<double, 6, 1> r;
    r << s[k].omega_b_radps, s[k].f_b_mps2;
    return r;
  };
  for (size_t k = 0; k < s.size(); ++k) mean += row(k);
  mean /= static_cast<double>(s.size());
  Eigen::Matrix<double, 6, 1> var = Eigen::Matrix<double, 6, 1>::Zero(), dvar = var;
  for (size_t k = 0; k < s.size(); ++k) {
    var += (row(k) - mean).cwiseAbs2();
    if (k > 0) dvar += (row(k) - row(k - 1)).cwiseAbs2();
  }
  var /= static_cast<double>(s.size() - 1);
  dvar /= 2.0 * static_cast<double>(s.size() - 1);  // white variance: var(diff) / 2
  Eigen::Vector2d out = Eigen::Vector2d::Zero();
  for (int i = 0; i < 6; ++i) {
    // A channel without noise (quantised, constant) carries no evidence of motion unless it moves.
    const double r = dvar[i] > 0.0 ? var[i] / dvar[i] : (var[i] > 0.0 ? 1e9 : 0.0);
    out[i / 3] = std::max(out[i / 3], r);
  }
  return out;
}

AlignMatrix fine_alignment_dynamics(const Eigen::Matrix3d& C, const FineAlignmentOptions& o) {
  const Eigen::Vector3d w_ie = earth::earth_rate_n_radps(o.lat_rad);
  const double wD = w_ie.z(), g = o.g_mps2;
  AlignMatrix A = AlignMatrix::Zero();
  A(V + 0, V + 1) = 2.0 * wD;  // Coriolis of the integrated velocity (the mechanisation has it)
  A(V + 1, V + 0) = -2.0 * wD;
  A(V + 0, E + 1) = g;
  A(V + 1, E + 0) = -g;
  // No transport rate: the mechanisation turns NED with the earth rate only (header).
  A.block<3, 3>(E, E) = -skew(w_ie);
  // b_a, m_a: not coupled (the tilt is the apparent one, header).
  A.block<3, 3>(E, BG) = -C;
  A.block<3, 3>(E, MG) = -C;
  for (int i = 0; i < 2; ++i) A(MA + i, MA + i) = -1.0 / o.accel_gm_tau_s;
  for (int i = 0; i < 3; ++i) A(MG + i, MG + i) = -1.0 / o.gyro_gm_tau_s;
  return A;
}

Result<FineAlignmentResult> fine_align(std::span<const ImuSample> s, const FineAlignmentOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  if (s.size() < 10) return Error::bad_input("record too short for fine alignment");
  // Said here, by the sample, rather than as a covariance gone indefinite later.
  for (size_t k = 0; k < s.size(); ++k) {
    const bool gyro = s[k].omega_b_radps.allFinite(), accel = s[k].f_b_mps2.allFinite();
    if (!gyro || !accel || !std::isfinite(s[k].t_s)) {
      return Error::bad_input("sample " + std::to_string(k) + " (t = " + std::to_string(s[k].t_s) +
                              " s) has a non-finite " +
                              (!gyro    ? "gyro"
                               : !accel ? "accelerometer"
                                        : "time") +
                              " reading: the alignment needs every sample of its record");
    }
  }
  const double duration = s.back().t_s - s.front().t_s;
  FineAlignmentResult out;
  out.disturbance_ratio = disturbance_ratio(s);
  out.base = o.base;
  if (o.base == AlignBase::kAuto) {
    out.base = out.disturbance_ratio.maxCoeff() > kDisturbanceRatio ? AlignBase::kDisturbed : AlignBase::kStatic;
    out.base_detected = true;
  }
  const bool disturbed = out.base == AlignBase::kDisturbed;
  const double coarse_s = disturbed ? o.disturbed_coarse_s : o.coarse_s;
  if (duration < coarse_s + 3.0 * o.step_s) {
    return Error::bad_input("record of " + std::to_string(duration) + " s is too short for fine alignment on a " +
                            align_base_name(out.base) + " base: record at least " +
                            std::to_string(coarse_s + 3.0 * o.step_s) + " s, and minutes for the azimuth");
  }
  const double lat = o.lat_rad, g = o.g_mps2;
  const Eigen::Vector3d w_ie = earth::earth_rate_n_radps(lat);
  const double wN = w_ie.x(), wD = w_ie.z();
  const Eigen::Vector3d g_n(0.0, 0.0, g);
  // Biases measured before (the rotation method) come off every sample.
  const Eigen::Vector3d b_given = o.gyro_bias_given_radps.value_or(Eigen::Vector3d::Zero());
  out.gyro_bias_given = o.gyro_bias_given_radps.has_value();
  // Prior sigmas, floored so that every covariance stays positive definite.
  constexpr double kTiny = 1e-15;
  const Eigen::Vector3d sigma_bg =
      (out.gyro_bias_given ? o.gyro_bias_given_sigma_radps : Eigen::Vector3d::Constant(o.gyro_bias_sigma_radps))
          .cwiseMax(kTiny);
  const double sigma_ba = std::max(o.accel_bias_sigma_mps2, kTiny);
  const double sigma_ma = std::max(o.accel_gm_sigma_mps2, kTiny), sigma_mg = std::max(o.gyro_gm_sigma_radps, kTiny);

  // Coarse start from the first coarse_s (compensated copy: a short window).
  size_t n_coarse = 0;
  while (n_coarse < s.size() && s[n_coarse].t_s - s.front().t_s < coarse_s) ++n_coarse;
  std::vector<ImuSample> cw(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(n_coarse));
  for (ImuSample& x : cw) x.omega_b_radps -= b_given;
  // Noise from the data, floored (0.0001 deg/rt-h, 0.1 ug/rt-Hz) so that
  // quantised or noise-free records keep R positive definite.
  const int diff_order = disturbed ? 6 : 1;
  const double N = std::max(1e-4 * 1.7453292519943295e-2 / 60.0,
                            o.gyro_arw_radpsqrts > 0.0 ? o.gyro_arw_radpsqrts : white_density(cw, true, diff_order));
  const double VRW = std::max(
      1e-7 * 9.80665, o.accel_vrw_mpspsqrts > 0.0 ? o.accel_vrw_mpspsqrts : white_density(cw, false, diff_order));
  const double T_coarse = s[n_coarse - 1].t_s - s.front().t_s + (s[1].t_s - s[0].t_s);
  Eigen::Matrix3d C;
  double s_tilt = VRW / std::sqrt(T_coarse) / g, s_az = N / std::sqrt(T_coarse) / wN;
  if (disturbed) {
    RB_TRY(ifa, inertial_frame_align(cw, lat, g));
    C = ifa.C_n_b;
    // The inertial-frame solution is a few times the static floor, and the
    // gyro noise walks the attitude over the window: started generously.
    s_tilt = 3.0 * std::hypot(s_tilt, N * std::sqrt(T_coarse));
    s_az = 3.0 * std::hypot(s_az, N * std::sqrt(T_coarse));
  } else {
    C = coarse_align(cw, {lat, 0.0, 0.0}).C_n_b;
  }

  // Initial covariance: eps0 = L z with z = [b_a b_g m_a m_g eta] (see header).
  Eigen::Matrix<double, 13, 13> Pz = Eigen::Matrix<double, 13, 13>::Zero();
  for (int i = 0; i < 2; ++i) Pz(i, i) = sigma_ba * sigma_ba;
  for (int i = 2; i < 5; ++i) Pz(i, i) = sigma_bg[i - 2] * sigma_bg[i - 2];
  for (int i = 5; i < 7; ++i) Pz(i, i) = sigma_ma * sigma_ma;
  for (int i = 7; i < 10; ++i) Pz(i, i) = sigma_mg * sigma_mg;
  Pz(10, 10) = Pz(11, 11) = s_tilt * s_tilt;
  Pz(12, 12) = s_az * s_az;
  Eigen::Matrix<double, kAlignStates, 13> L = Eigen::Matrix<double, kAlignStates, 13>::Zero();
  for (int part = 0; part < 2; ++part) {  // biases, then drifts: both absorbed alike
    const int za = part == 0 ? 0 : 5, zg = part == 0 ? 2 : 7;
    const int xa = part == 0 ? BA : MA, xg = part == 0 ? BG : MG;
    for (int j = 0; j < 2; ++j) L(xa + j, za + j) = 1.0;  // the tilt is the apparent one: no eps term
    for (int j = 0; j < 3; ++j) {
      L(E + 2, zg + j) = C(1, j) / wN;  // eps_D = (C b_g)_E / w_N
      L(xg + j, zg + j) = 1.0;
    }
  }
  L(E + 0, 10) = 1.0;
  L(E + 1, 11) = 1.0;
  L(E + 2, 12) = 1.0;
  L.row(E + 2) += (wD / wN) * L.row(E + 0);
  AlignMatrix P = symmetric(AlignMatrix(L * Pz * L.transpose()));
  for (int i = 0; i < 2; ++i) P(V + i, V + i) = o.velocity_noise_mps * o.velocity_noise_mps;

  out.gyro_arw_radpsqrts = N;
  out.accel_vrw_mpspsqrts = VRW;

  MeasVector R0;
  R0 << o.velocity_noise_mps * o.velocity_noise_mps, o.velocity_noise_mps * o.velocity_noise_mps, N * N / o.step_s,
      N * N / o.step_s, N * N / o.step_s;
  MeasVector R = R0;
  AlignVector x = AlignVector::Zero();
  Eigen::Vector2d v = Eigen::Vector2d::Zero();
  std::vector<Step> steps;
  std::vector<std::pair<double, Eigen::Matrix3d>> nominal;  // t and C after each step's reset
  steps.reserve(static_cast<size_t>(duration / o.step_s) + 2);
  nominal.reserve(steps.capacity());
  const double motion_radps = 3.5e-4;  // the rate measurement assumes rest
  int adapt_k = 0;
  Eigen::Vector3d sum_w_all = Eigen::Vector3d::Zero(), sum_f_all = Eigen::Vector3d::Zero();
  for (const ImuSample& x0 : cw) {
    sum_w_all += x0.omega_b_radps;
    sum_f_all += x0.f_b_mps2;
  }

  size_t k = n_coarse;
  const double t_start = s[n_coarse - 1].t_s;
  const double dt_sample = s[1].t_s - s[0].t_s;
  while (k < s.size()) {
    // Nominal propagation over one step (RK4 on Eq. 1, Eq. 9 for velocity).
    const double t0 = s[k - 1].t_s;
    Eigen::Vector3d sum_w = Eigen::Vector3d::Zero();
    size_t m = 0;
    const Eigen::Matrix3d W_in = skew(w_ie);
    for (; k < s.size() && (m == 0 || s[k].t_s - t0 <= o.step_s + 1e-9); ++k, ++m) {
      const double dt = s[k].t_s - s[k - 1].t_s;
      const Eigen::Vector3d w_b = s[k].omega_b_radps - b_given;
      const Eigen::Matrix3d Wb = skew(w_b);
      const auto f = [&](const Eigen::Matrix3d& Cx) -> Eigen::Matrix3d { return Cx * Wb - W_in * Cx; };
      const Eigen::Matrix3d k1 = f(C), k2 = f(C + 0.5 * dt * k1), k3 = f(C + 0.5 * dt * k2), k4 = f(C + dt * k3);
      C += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      const Eigen::Vector3d fn = C * s[k].f_b_mps2 + g_n;
      v += dt * Eigen::Vector2d(fn.x() + 2.0 * wD * v.y(), fn.y() - 2.0 * wD * v.x());
      sum_w += w_b;
      sum_f_all += s[k].f_b_mps2;
    }
    sum_w_all += sum_w;
    C = orthonormalize(C);
    const double dT = s[k - 1].t_s - t0;
    const Eigen::Vector3d mean_w = sum_w / static_cast<double>(m);

    // Error-state transition over the step.
    const AlignMatrix A = fine_alignment_dynamics(C, o);
    const AlignMatrix Ad = A * dT;
    const AlignMatrix Phi = AlignMatrix::Identity() + Ad + 0.5 * Ad * Ad + Ad * Ad * Ad / 6.0;
    AlignMatrix Qc = AlignMatrix::Zero();
    for (int i = 0; i < 2; ++i) Qc(V + i, V + i) = VRW * VRW;
    for (int i = 0; i < 3; ++i) Qc(E + i, E + i) = N * N;
    for (int i = 0; i < 2; ++i) Qc(MA + i, MA + i) = 2.0 * sigma_ma * sigma_ma / o.accel_gm_tau_s;
    for (int i = 0; i < 3; ++i) Qc(MG + i, MG + i) = 2.0 * sigma_mg * sigma_mg / o.gyro_gm_tau_s;
    const AlignMatrix Q = symmetric(AlignMatrix(Qc * dT + (A * Qc + Qc * A.transpose()) * dT * dT / 2.0 +
                                                A * Qc * A.transpose() * dT * dT * dT / 3.0));
    const AlignVector x_prior = Phi * x;
    const AlignMatrix P_prior = symmetric(AlignMatrix(Phi * P * Phi.transpose() + Q));

    // Measurements: the integrated velocity and the gyro-derived rate error.
    MeasVector z;
    z.head<2>() = v;
    z.tail<3>() = w_ie - C * mean_w;
    Hmat H = Hmat::Zero();
    H(0, V + 0) = 1.0;
    H(1, V + 1) = 1.0;
    H.block<3, 3>(2, E) = -skew(w_ie);
    H.block<3, 3>(2, BG) = -C;
    H.block<3, 3>(2, MG) = -C;
    // The gyro noise of this step drove eps (and, through g, V) and is the
    // rate measurement's noise.
    Gain S = Gain::Zero();
    const double n2 = N * N * static_cast<double>(m) * dt_sample / std::max(dT, 1e-12);
    S.block<3, 3>(E, 2) = n2 * Eigen::Matrix3d::Identity();
    S(V + 0, 2 + 1) = g * n2 * dT / 2.0;
    S(V + 1, 2 + 0) = -g * n2 * dT / 2.0;
    MeasVector Rstep = R;
    Rstep.tail<3>() *= o.step_s / std::max(dT, 1e-9);  // a shorter last step averages less
    // On a disturbed base the mean rate over a step is not the earth rate.
    const bool use_rate = !disturbed && (C * mean_w - w_ie).norm() < motion_radps;
    if (!use_rate) {  // drop the rate rows
      H.bottomRows<3>().setZero();
      S.rightCols<3>().setZero();
      z.tail<3>().setZero();
    }
    const MeasVector nu = z - H * x_prior;
    const MeasMatrix HS = H * S;
    MeasMatrix Sinn = H * P_prior * H.transpose() + MeasMatrix(Rstep.asDiagonal()) + HS + HS.transpose();
    if (!use_rate) Sinn.bottomRightCorner<3, 3>() = Rstep.tail<3>().asDiagonal();
    Sinn = symmetric(Sinn);
    Eigen::Matrix<double, kMeas, kAlignStates> Kt;
    if (!solve_spd<kMeas, kAlignStates>(
            Sinn, Eigen::Matrix<double, kMeas, kAlignStates>((P_prior * H.transpose() + S).transpose()), &Kt)) {
      return Error::bad_input("fine alignment: the innovation covariance at t = " + std::to_string(s[k - 1].t_s) +
                              " s is not positive definite (numerical breakdown; check the noise settings)");
    }
    Gain K = Kt.transpose();
    if (s[k - 1].t_s - t_start < o.leveling_s) {  // leveling: hold azimuth and gyro states
      K.row(E + 2).setZero();
      K.middleRows<3>(BG).setZero();
      K.middleRows<3>(MG).setZero();
    }
    const AlignMatrix IKH = AlignMatrix::Identity() - K * H;
    AlignVector x_post = x_prior + K * nu;
    AlignMatrix P_post = IKH * P_prior * IKH.transpose() + K * Rstep.asDiagonal() * K.transpose() -
                         IKH * S * K.transpose() - K * S.transpose() * IKH.transpose();
    P_post = symmetric(P_post);
    if (!x_post.allFinite() || !P_post.allFinite()) {
      return Error::bad_input("fine alignment: the filter diverged at t = " + std::to_string(s[k - 1].t_s) +
                              " s (non-finite state)");
    }
    if (o.adaptive) {
      // Sage-Husa on the diagonal, clamped so R stays positive definite.
      ++adapt_k;
      const double d = (1.0 - o.forgetting) / (1.0 - std::pow(o.forgetting, adapt_k));
      const MeasVector est = (nu * nu.transpose() - H * P_prior * H.transpose() - HS - HS.transpose()).diagonal();
      // The velocity rows only. The rate rows' noise is the gyro white noise
      // that also drives eps (the cross-covariance S), measured from the data:
      // below it [P S; S^T R] would be indefinite, and above it (the
      // estimator's scatter clamped from below drifts up) the filter stops
      // using the noise it knows, which moved the tilt several data sigmas.
      for (int i = 0; i < 2; ++i) R[i] = std::clamp((1.0 - d) * R[i] + d * est[i], 0.01 * R0[i], 100.0 * R0[i]);
    }

    // Reset: attitude and velocity errors go into the nominal solution.
    C = apply_correction(C, x_post.segment<3>(E));
    v -= x_post.segment<2>(V);
    x = x_post;
    x.segment<2>(V).setZero();
    x.segment<3>(E).setZero();
    P = P_post;
    steps.push_back({Phi, K, H, nu, Sinn, x, P_post});
    nominal.emplace_back(s[k - 1].t_s, C);
  }

  // Final estimate at the last sample.
  out.C_n_b = C;
  out.euler = euler_from_dcm(C);
  out.sigma_rad = sqrt_diag(euler_covariance(C, P.block<3, 3>(E, E)));
  out.gyro_bias_radps = b_given + x.segment<3>(BG) + x.segment<3>(MG);
  out.sigma_gyro_bias_radps =
      (P.block<3, 3>(BG, BG) + P.block<3, 3>(MG, MG) + P.block<3, 3>(BG, MG) + P.block<3, 3>(MG, BG))
          .diagonal()
          .cwiseMax(0.0)
          .cwiseSqrt();
  out.R_final_diag = R;

  // Floors and what limits each angle (header, docs/estimation.md).
  const double W = std::abs(wN);  // omega_ie cos L
  out.tilt_floor_rad = VRW / (g * std::sqrt(duration));
  const double var_b = sigma_ba * sigma_ba + gm_mean_variance(sigma_ma, o.accel_gm_tau_s, duration);
  const Eigen::Vector3d f_ref = C.transpose() * (-g_n);  // the gravity direction found, in the body
  const Leveling lb = level_from_accel(f_ref, Eigen::Vector3d::Constant(std::sqrt(var_b)));
  out.sigma_tilt_bias_limited_rad = {std::hypot(out.sigma_rad.x(), lb.sigma_roll_rad),
                                     std::hypot(out.sigma_rad.y(), lb.sigma_pitch_rad)};
  // A north tilt error turns the vertical earth rate into the east: tan L of it in yaw.
  out.sigma_rad.z() = std::hypot(out.sigma_rad.z(), std::abs(std::tan(lat)) * std::sqrt(var_b) / g);
  out.sigma_yaw_data_limited_rad = N / (std::sqrt(duration) * W);
  double var_bE = 0.0;
  for (int j = 0; j < 3; ++j) var_bE += C(1, j) * C(1, j) * (sigma_bg[j] * sigma_bg[j] + sigma_mg * sigma_mg);
  out.sigma_yaw_bias_limited_rad = std::sqrt(var_bE) / W;
  const bool bias_limited = out.sigma_yaw_bias_limited_rad > out.sigma_yaw_data_limited_rad;
  out.yaw_limited_by = bias_limited ? "gyro_bias_prior" : "data";
  out.yaw_floor_rad = std::max(out.sigma_yaw_bias_limited_rad, out.sigma_yaw_data_limited_rad);

  // Feasibility from the data: the white-noise floor, and on a still base the
  // size of the measured horizontal earth rate.
  constexpr double kMaxYawSigma = 0.35;  // 20 deg: beyond, the small-angle filter and the azimuth mean nothing
  if (out.sigma_yaw_data_limited_rad > kMaxYawSigma) {
    out.gyrocompass_feasible = false;
    out.feasibility_reason = "the gyro white noise alone leaves the azimuth above 20 deg (1-sigma) over this record";
  } else if (!disturbed) {
    const double n_all = static_cast<double>(s.size());
    const Leveling lv = level_from_accel(sum_f_all / n_all, Eigen::Vector3d::Zero());
    const Eigen::Vector3d w_l = rot_y(lv.pitch_rad) * rot_x(lv.roll_rad) * (sum_w_all / n_all);
    const double h = std::hypot(w_l.x(), w_l.y()), sigma_h = N / std::sqrt(duration);
    if (std::abs(h - W) > 0.35 * W + 3.0 * sigma_h) {
      out.gyrocompass_feasible = false;
      out.feasibility_reason = "the measured horizontal rate (" + std::to_string(h * 206264.80624709636 / 3600.0) +
                               " deg/h) is not the earth's (" + std::to_string(W * 206264.80624709636 / 3600.0) +
                               " deg/h): the gyro errors are too large to gyrocompass";
    }
  }

  // Smoother (x relative to each step's post-reset nominal).
  // The leveling steps hold part of the gain, which the smoother cannot take
  // (correlated_smoother.h): it smooths from the first step after them, and
  // the leveling steps keep their filtered estimate.
  std::vector<AlignVector> xs;
  std::vector<AlignMatrix> Ps;
  size_t first_smoothed = 0;
  while (first_smoothed < steps.size() && nominal[first_smoothed].first - t_start < o.leveling_s) ++first_smoothed;
  if (first_smoothed == steps.size()) first_smoothed = steps.size() - 1;  // all leveling: the last step only
  if (o.smooth) {
    const std::span<const Step> optimal = std::span<const Step>(steps).subspan(first_smoothed);
    if (Status st = smooth_correlated(optimal, &xs, &Ps); !st) return st.error();
  }
  out.history.reserve(steps.size());
  for (size_t i = 0; i < steps.size(); ++i) {
    const Step& st = steps[i];
    const Eigen::Matrix3d& Ci = nominal[i].second;
    AlignmentPoint p;
    p.t_s = nominal[i].first;
    p.filtered = euler_from_dcm(Ci);
    p.sigma_filtered_rad = sqrt_diag(euler_covariance(Ci, st.P_post.block<3, 3>(E, E)));
    const bool sm = o.smooth && i >= first_smoothed;
    const AlignVector& xsm = sm ? xs[i - first_smoothed] : st.x_post;
    const AlignMatrix& Psm = sm ? Ps[i - first_smoothed] : st.P_post;
    p.smoothed = corrected(Ci, xsm.segment<3>(E));
    p.sigma_smoothed_rad = sqrt_diag(euler_covariance(Ci, Psm.block<3, 3>(E, E)));
    p.gyro_bias_radps = b_given + st.x_post.segment<3>(BG) + st.x_post.segment<3>(MG);
    out.history.push_back(p);
  }
  out.initial_smoothed = out.history[first_smoothed].smoothed;
  out.sigma_initial_smoothed_rad = out.history[first_smoothed].sigma_smoothed_rad;
  out.initial_smoothed_t_s = out.history[first_smoothed].t_s;
  return out;
}

}  // namespace ratebench::estimation
