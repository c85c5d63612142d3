#include "ratebench/estimation/fine_alignment.h"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "ratebench/core/earth.h"
#include "ratebench/estimation/coarse_alignment.h"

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

struct Step {
  double t_s;
  Eigen::Matrix3d C_post;            // nominal after the reset
  AlignVector x_post;                // state after the reset (eps, V zero)
  AlignVector reset;                 // what the reset moved into the nominal
  AlignVector x_prior;               // prior of this step (before its update)
  AlignMatrix P_prior, P_post, Phi;  // Phi: from the previous step to this one
};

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

EulerZyx corrected(const Eigen::Matrix3d& C, const Eigen::Vector3d& eps) {
  return euler_from_dcm(orthonormalize((Eigen::Matrix3d::Identity() + skew(eps)) * C));
}

// White noise density from first differences: var(diff) = 2 sigma^2.
double white_density(std::span<const ImuSample> s, bool gyro) {
  double sum = 0.0;
  size_t n = 0;
  for (size_t i = 1; i < s.size(); ++i) {
    const Eigen::Vector3d d = gyro ? s[i].omega_b_radps - s[i - 1].omega_b_radps : s[i].f_b_mps2 - s[i - 1].f_b_mps2;
    sum += d.squaredNorm();
    n += 3;
  }
  const double dt = (s.back().t_s - s.front().t_s) / static_cast<double>(s.size() - 1);
  return std::sqrt(0.5 * sum / static_cast<double>(n) * dt);
}

}  // namespace

Result<FineAlignmentResult> fine_align(std::span<const ImuSample> s, const FineAlignmentOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error::bad_input(why);
  if (s.size() < 10) return Error::bad_input("record too short for fine alignment");
  const double duration = s.back().t_s - s.front().t_s;
  if (duration < o.coarse_s + 3.0 * o.step_s) {
    return Error::bad_input("record of " + std::to_string(duration) +
                            " s is too short for fine alignment: record at least " +
                            std::to_string(o.coarse_s + 3.0 * o.step_s) + " s, and minutes for the azimuth");
  }
  const double lat = o.lat_rad, g = o.g_mps2;
  const Eigen::Vector3d w_ie = earth::earth_rate_n_radps(lat);
  const double wN = w_ie.x(), wD = w_ie.z();
  const Eigen::Vector3d g_n(0.0, 0.0, g);
  const double Rm = earth::meridian_radius_m(lat), Rn = earth::prime_vertical_radius_m(lat);

  // Coarse start from the first coarse_s.
  size_t n_coarse = 0;
  while (n_coarse < s.size() && s[n_coarse].t_s - s.front().t_s < o.coarse_s) ++n_coarse;
  // Noise from the data, floored (0.0001 deg/rt-h, 0.1 ug/rt-Hz) so that
  // quantised or noise-free records keep R positive definite.
  const double N =
      std::max(1e-4 * 1.7453292519943295e-2 / 60.0,
               o.gyro_arw_radpsqrts > 0.0 ? o.gyro_arw_radpsqrts : white_density(s.subspan(0, n_coarse), true));
  const double VRW =
      std::max(1e-7 * 9.80665,
               o.accel_vrw_mpspsqrts > 0.0 ? o.accel_vrw_mpspsqrts : white_density(s.subspan(0, n_coarse), false));
  const CoarseAlignment coarse = coarse_align(s.subspan(0, n_coarse), {lat, 0.0, 0.0});
  Eigen::Matrix3d C = coarse.C_n_b;
  const double T_coarse = s[n_coarse - 1].t_s - s.front().t_s + (s[1].t_s - s[0].t_s);

  // Initial covariance: eps0 = L z with z = [b_a b_g m_a m_g eta] (see header).
  Eigen::Matrix<double, 13, 13> Pz = Eigen::Matrix<double, 13, 13>::Zero();
  for (int i = 0; i < 2; ++i) Pz(i, i) = o.accel_bias_sigma_mps2 * o.accel_bias_sigma_mps2;
  for (int i = 2; i < 5; ++i) Pz(i, i) = o.gyro_bias_sigma_radps * o.gyro_bias_sigma_radps;
  for (int i = 5; i < 7; ++i) Pz(i, i) = o.accel_gm_sigma_mps2 * o.accel_gm_sigma_mps2;
  for (int i = 7; i < 10; ++i) Pz(i, i) = o.gyro_gm_sigma_radps * o.gyro_gm_sigma_radps;
  const double s_tilt = VRW / std::sqrt(T_coarse) / g, s_az = N / std::sqrt(T_coarse) / wN;
  Pz(10, 10) = Pz(11, 11) = s_tilt * s_tilt;
  Pz(12, 12) = s_az * s_az;
  Eigen::Matrix<double, kAlignStates, 13> L = Eigen::Matrix<double, kAlignStates, 13>::Zero();
  for (int part = 0; part < 2; ++part) {  // biases, then drifts: both absorbed alike
    const int za = part == 0 ? 0 : 5, zg = part == 0 ? 2 : 7;
    const int xa = part == 0 ? BA : MA, xg = part == 0 ? BG : MG;
    for (int j = 0; j < 2; ++j) {
      L(E + 1, za + j) = -C(0, j) / g;  // eps_E = -(C b_a)_N / g
      L(E + 0, za + j) = C(1, j) / g;   // eps_N = (C b_a)_E / g
      L(xa + j, za + j) = 1.0;
    }
    for (int j = 0; j < 3; ++j) {
      L(E + 2, zg + j) = C(1, j) / wN;  // eps_D = (C b_g)_E / w_N + (w_D / w_N) eps_N
      L(xg + j, zg + j) = 1.0;
    }
  }
  L(E + 0, 10) = 1.0;
  L(E + 1, 11) = 1.0;
  L(E + 2, 12) = 1.0;
  L.row(E + 2) += (wD / wN) * L.row(E + 0);
  AlignMatrix P = symmetric(AlignMatrix(L * Pz * L.transpose()));
  for (int i = 0; i < 2; ++i) P(V + i, V + i) = o.velocity_noise_mps * o.velocity_noise_mps;

  FineAlignmentResult out;
  out.gyro_arw_radpsqrts = N;
  out.accel_vrw_mpspsqrts = VRW;
  out.gyrocompass_feasible = std::sqrt(P(E + 2, E + 2)) < 0.35;  // 20 deg: beyond, small angles fail

  MeasVector R0;
  R0 << o.velocity_noise_mps * o.velocity_noise_mps, o.velocity_noise_mps * o.velocity_noise_mps, N * N / o.step_s,
      N * N / o.step_s, N * N / o.step_s;
  MeasVector R = R0;
  AlignVector x = AlignVector::Zero();
  Eigen::Vector2d v = Eigen::Vector2d::Zero();
  std::vector<Step> steps;
  steps.reserve(static_cast<size_t>(duration / o.step_s) + 2);
  const double motion_radps = 3.5e-4;  // the rate measurement assumes rest
  int adapt_k = 0;

  size_t k = n_coarse;
  const double t_start = s[n_coarse - 1].t_s;
  while (k < s.size()) {
    // Nominal propagation over one step (RK4 on Eq. 1, Eq. 9 for velocity).
    const double t0 = s[k - 1].t_s;
    Eigen::Vector3d sum_w = Eigen::Vector3d::Zero();
    size_t m = 0;
    const Eigen::Matrix3d W_in = skew(w_ie);
    for (; k < s.size() && (m == 0 || s[k].t_s - t0 <= o.step_s + 1e-9); ++k, ++m) {
      const double dt = s[k].t_s - s[k - 1].t_s;
      const Eigen::Matrix3d Wb = skew(s[k].omega_b_radps);
      const auto f = [&](const Eigen::Matrix3d& Cx) -> Eigen::Matrix3d { return Cx * Wb - W_in * Cx; };
      const Eigen::Matrix3d k1 = f(C), k2 = f(C + 0.5 * dt * k1), k3 = f(C + 0.5 * dt * k2), k4 = f(C + dt * k3);
      C += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      const Eigen::Vector3d fn = C * s[k].f_b_mps2 + g_n;
      v += dt * Eigen::Vector2d(fn.x() + 2.0 * wD * v.y(), fn.y() - 2.0 * wD * v.x());
      sum_w += s[k].omega_b_radps;
    }
    C = orthonormalize(C);
    const double dT = s[k - 1].t_s - t0;
    const Eigen::Vector3d mean_w = sum_w / static_cast<double>(m);

    // Error-state transition over the step.
    AlignMatrix A = AlignMatrix::Zero();
    A(V + 0, V + 1) = 2.0 * wD;
    A(V + 1, V + 0) = -2.0 * wD;
    A(V + 0, E + 1) = g;
    A(V + 1, E + 0) = -g;
    A.block<3, 3>(E, E) = -skew(w_ie);
    A(E + 0, V + 1) = -1.0 / Rn;
    A(E + 1, V + 0) = 1.0 / Rm;
    A(E + 2, V + 1) = std::tan(lat) / Rn;
    A.block<2, 2>(V, BA) = C.block<2, 2>(0, 0);
    A.block<2, 2>(V, MA) = C.block<2, 2>(0, 0);
    A.block<3, 3>(E, BG) = -C;
    A.block<3, 3>(E, MG) = -C;
    for (int i = 0; i < 2; ++i) A(MA + i, MA + i) = -1.0 / o.accel_gm_tau_s;
    for (int i = 0; i < 3; ++i) A(MG + i, MG + i) = -1.0 / o.gyro_gm_tau_s;
    const AlignMatrix Ad = A * dT;
    const AlignMatrix Phi = AlignMatrix::Identity() + Ad + 0.5 * Ad * Ad + Ad * Ad * Ad / 6.0;
    AlignMatrix Qc = AlignMatrix::Zero();
    for (int i = 0; i < 2; ++i) Qc(V + i, V + i) = VRW * VRW;
    for (int i = 0; i < 3; ++i) Qc(E + i, E + i) = N * N;
    for (int i = 0; i < 2; ++i)
      Qc(MA + i, MA + i) = 2.0 * o.accel_gm_sigma_mps2 * o.accel_gm_sigma_mps2 / o.accel_gm_tau_s;
    for (int i = 0; i < 3; ++i)
      Qc(MG + i, MG + i) = 2.0 * o.gyro_gm_sigma_radps * o.gyro_gm_sigma_radps / o.gyro_gm_tau_s;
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
    const double n2 = N * N * static_cast<double>(m) * (s[1].t_s - s[0].t_s) / std::max(dT, 1e-12);
    S.block<3, 3>(E, 2) = n2 * Eigen::Matrix3d::Identity();
    S(V + 0, 2 + 1) = g * n2 * dT / 2.0;
    S(V + 1, 2 + 0) = -g * n2 * dT / 2.0;
    MeasVector Rstep = R;
    Rstep.tail<3>() *= o.step_s / std::max(dT, 1e-9);  // a shorter last step averages less
    const bool at_rest = (C * mean_w - w_ie).norm() < motion_radps;
    if (!at_rest) {  // drop the rate rows while the base moves
      H.bottomRows<3>().setZero();
      S.rightCols<3>().setZero();
      z.tail<3>().setZero();
    }
    const MeasVector nu = z - H * x_prior;
    const MeasMatrix HS = H * S;
    MeasMatrix Sinn = H * P_prior * H.transpose() + MeasMatrix(Rstep.asDiagonal()) + HS + HS.transpose();
    if (!at_rest) Sinn.bottomRightCorner<3, 3>() = Rstep.tail<3>().asDiagonal();
    Gain K = (P_prior * H.transpose() + S) * Sinn.ldlt().solve(MeasMatrix::Identity());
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
    if (o.adaptive) {
      // Sage-Husa on the diagonal, clamped so R stays positive definite.
      ++adapt_k;
      const double d = (1.0 - o.forgetting) / (1.0 - std::pow(o.forgetting, adapt_k));
      const MeasVector est = (nu * nu.transpose() - H * P_prior * H.transpose() - HS - HS.transpose()).diagonal();
      for (int i = 0; i < kMeas; ++i) {
        if (!at_rest && i >= 2) continue;
        // The rate rows' white part is the gyro noise that also drives eps
        // (the cross-covariance S); below it [P S; S^T R] would stop being
        // positive definite, so they adapt upwards only.
        const double lo = i >= 2 ? R0[i] : 0.01 * R0[i];
        R[i] = std::clamp((1.0 - d) * R[i] + d * est[i], lo, 100.0 * R0[i]);
      }
    }

    // Reset: attitude and velocity errors go into the nominal solution.
    AlignVector reset = AlignVector::Zero();
    reset.segment<2>(V) = x_post.segment<2>(V);
    reset.segment<3>(E) = x_post.segment<3>(E);
    C = orthonormalize((Eigen::Matrix3d::Identity() + skew(x_post.segment<3>(E))) * C);
    v -= x_post.segment<2>(V);
    x = x_post - reset;
    P = P_post;
    steps.push_back({s[k - 1].t_s, C, x, reset, x_prior, P_prior, P_post, Phi});
  }

  // Final estimate at the last sample.
  out.C_n_b = C;
  out.euler = euler_from_dcm(C);
  out.sigma_rad = sqrt_diag(euler_covariance(C, P.block<3, 3>(E, E)));
  out.gyro_bias_radps = x.segment<3>(BG) + x.segment<3>(MG);
  out.sigma_gyro_bias_radps =
      (P.block<3, 3>(BG, BG) + P.block<3, 3>(MG, MG) + P.block<3, 3>(BG, MG) + P.block<3, 3>(MG, BG))
          .diagonal()
          .cwiseMax(0.0)
          .cwiseSqrt();
  out.accel_bias_mps2 = x.segment<2>(BA) + x.segment<2>(MA);
  out.R_final_diag = R;

  // RTS smoother (x relative to each step's post-reset nominal).
  std::vector<AlignVector> xs(steps.size());
  std::vector<AlignMatrix> Ps(steps.size());
  xs.back() = steps.back().x_post;
  Ps.back() = steps.back().P_post;
  if (o.smooth) {
    for (size_t i = steps.size() - 1; i-- > 0;) {
      const Step& cur = steps[i];
      const Step& nxt = steps[i + 1];
      // A = P+_i Phi^T (P-_{i+1})^-1, solved: A^T = (P-)^-1 Phi P+.
      const AlignMatrix At = nxt.P_prior.ldlt().solve(nxt.Phi * cur.P_post);
      const AlignVector ahead = xs[i + 1] + nxt.reset;  // relative to the next step's prior nominal
      xs[i] = cur.x_post + At.transpose() * (ahead - nxt.x_prior);
      Ps[i] = symmetric(AlignMatrix(cur.P_post + At.transpose() * (Ps[i + 1] - nxt.P_prior) * At));
    }
  }
  out.history.reserve(steps.size());
  for (size_t i = 0; i < steps.size(); ++i) {
    const Step& st = steps[i];
    AlignmentPoint p;
    p.t_s = st.t_s;
    p.filtered = euler_from_dcm(st.C_post);
    p.sigma_filtered_rad = sqrt_diag(euler_covariance(st.C_post, st.P_post.block<3, 3>(E, E)));
    const AlignVector& xsm = o.smooth ? xs[i] : st.x_post;
    const AlignMatrix& Psm = o.smooth ? Ps[i] : st.P_post;
    p.smoothed = corrected(st.C_post, xsm.segment<3>(E));
    p.sigma_smoothed_rad = sqrt_diag(euler_covariance(st.C_post, Psm.block<3, 3>(E, E)));
    p.gyro_bias_radps = st.x_post.segment<3>(BG) + st.x_post.segment<3>(MG);
    out.history.push_back(p);
  }
  out.initial_smoothed = out.history.front().smoothed;
  out.sigma_initial_smoothed_rad = out.history.front().sigma_smoothed_rad;
  return out;
}

}  // namespace ratebench::estimation
