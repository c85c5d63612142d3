#include "ratebench/estimation/coarse_alignment.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>

#include "ratebench/core/earth.h"

namespace ratebench::estimation {

bool CoarseAlignmentOptions::IsValid(std::string* why) const {
  if (!(std::abs(lat_rad) < 1.5)) {  // ~86 deg: beyond it gyrocompassing is meaningless
    if (why) *why = "latitude must be within +-86 deg for gyrocompassing";
    return false;
  }
  if (accel_bias_sigma_mps2 < 0.0 || gyro_bias_sigma_radps < 0.0) {
    if (why) *why = "bias priors must not be negative";
    return false;
  }
  return true;
}

Leveling level_from_accel(const Eigen::Vector3d& f, const Eigen::Vector3d& sf) {
  Leveling l;
  l.roll_rad = std::atan2(-f.y(), -f.z());
  const double h = std::hypot(f.y(), f.z());
  l.pitch_rad = std::atan2(f.x(), h);
  const double g2 = f.squaredNorm();
  // First-order propagation of the mean's sigma through the two arctangents.
  l.sigma_roll_rad = std::sqrt(f.z() * f.z() * sf.y() * sf.y() + f.y() * f.y() * sf.z() * sf.z()) / (h * h);
  l.sigma_pitch_rad =
      std::sqrt(h * h * sf.x() * sf.x() +
                (f.x() * f.x() / (h * h)) * (f.y() * f.y() * sf.y() * sf.y() + f.z() * f.z() * sf.z() * sf.z())) /
      g2;
  return l;
}

double gyrocompass_yaw(const Leveling& level, const Eigen::Vector3d& w) {
  const Eigen::Vector3d w_l = rot_y(level.pitch_rad) * rot_x(level.roll_rad) * w;
  return wrap_two_pi(std::atan2(-w_l.y(), w_l.x()));
}

CoarseAlignment coarse_align(std::span<const ImuSample> samples, const CoarseAlignmentOptions& o) {
  CoarseAlignment out;
  out.samples = samples.size();
  Eigen::Vector3d mf = Eigen::Vector3d::Zero(), mw = Eigen::Vector3d::Zero();
  for (const ImuSample& s : samples) {
    mf += s.f_b_mps2;
    mw += s.omega_b_radps;
  }
  const double n = static_cast<double>(samples.size());
  mf /= n;
  mw /= n;
  Eigen::Vector3d vf = Eigen::Vector3d::Zero(), vw = Eigen::Vector3d::Zero();
  for (const ImuSample& s : samples) {
    vf += (s.f_b_mps2 - mf).cwiseAbs2();
    vw += (s.omega_b_radps - mw).cwiseAbs2();
  }
  const Eigen::Vector3d sf =
      (vf / (n * (n - 1.0)) + Eigen::Vector3d::Constant(o.accel_bias_sigma_mps2 * o.accel_bias_sigma_mps2)).cwiseSqrt();
  const Eigen::Vector3d sw =
      (vw / (n * (n - 1.0)) + Eigen::Vector3d::Constant(o.gyro_bias_sigma_radps * o.gyro_bias_sigma_radps)).cwiseSqrt();

  const Leveling l = level_from_accel(mf, sf);
  out.euler.roll_rad = l.roll_rad;
  out.euler.pitch_rad = l.pitch_rad;
  out.euler.yaw_rad = gyrocompass_yaw(l, mw);
  out.C_n_b = dcm_from_euler(out.euler);
  out.mean_f_b_mps2 = mf;
  out.mean_omega_b_radps = mw;
  // The east component of the gyro error sets the azimuth error; with equal
  // horizontal sigmas it is their rms.
  const double sigma_h = std::sqrt(0.5 * (sw.x() * sw.x() + sw.y() * sw.y()));
  out.sigma_rad = {l.sigma_roll_rad, l.sigma_pitch_rad, sigma_h / (earth::kRate_radps * std::cos(o.lat_rad))};
  return out;
}

Result<InertialFrameAlignment> inertial_frame_align(std::span<const ImuSample> s, double lat_rad, double g_mps2) {
  if (s.size() < 10) return Error::bad_input("inertial-frame alignment needs at least 10 samples");
  const Eigen::Vector3d w = earth::earth_rate_n_radps(lat_rad);
  const double W = w.norm();
  const Eigen::Matrix3d Wx = skew(w), Wx2 = Wx * Wx;
  const Eigen::Vector3d f_n(0.0, 0.0, -g_mps2);
  Eigen::Matrix3d C_b0_b = Eigen::Matrix3d::Identity();
  Eigen::Vector3d v_b0 = Eigen::Vector3d::Zero();
  Eigen::Matrix3d B = Eigen::Matrix3d::Zero();
  for (size_t k = 1; k < s.size(); ++k) {
    const double dt = s[k].t_s - s[k - 1].t_s;
    const Eigen::Vector3d phi = s[k].omega_b_radps * dt;
    const Eigen::Matrix3d C_prev = C_b0_b;
    const double a = phi.norm();
    if (a > 0.0) C_b0_b = C_b0_b * Eigen::AngleAxisd(a, phi / a).toRotationMatrix();
    v_b0 += 0.5 * dt * (C_prev + C_b0_b) * s[k].f_b_mps2;
    const double t = s[k].t_s - s[0].t_s, x = W * t;
    const Eigen::Matrix3d M =
        t * Eigen::Matrix3d::Identity() + (1.0 - std::cos(x)) / (W * W) * Wx + (x - std::sin(x)) / (W * W * W) * Wx2;
    B += (M * f_n) * v_b0.transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(B, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  const Eigen::Matrix3d C_n0_b0 = svd.matrixU() * D * svd.matrixV().transpose();
  if (!C_n0_b0.allFinite() || !(svd.singularValues()(1) > 0.0)) {
    return Error::bad_input("inertial-frame alignment: the specific force does not determine the attitude");
  }
  const double T = s.back().t_s - s.front().t_s;
  const Eigen::Matrix3d C_n0_n_T =
      Eigen::AngleAxisd(W * T, w / W).toRotationMatrix();  // exp([w x] T): NED turns with the earth
  InertialFrameAlignment out;
  out.C_n_b_start = C_n0_b0;
  out.C_n_b = orthonormalize(C_n0_n_T.transpose() * C_n0_b0 * C_b0_b);
  return out;
}

}  // namespace ratebench::estimation
