#include "ratebench/estimation/coarse_alignment.h"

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

}  // namespace ratebench::estimation
