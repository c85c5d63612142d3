#pragma once
// Attitude conventions, written down once for the whole project.
//
//   Navigation frame n: NED (x north, y east, z down).
//   Body frame b: the IMU's axes as labelled on the unit.
//   C_n_b: the direction cosine matrix that rotates body-frame vectors into
//          NED: v_n = C_n_b * v_b.
//   Euler angles: ZYX (yaw psi, then pitch theta, then roll phi), so that
//          C_n_b = Rz(psi) * Ry(theta) * Rx(phi), each R an active rotation.
//          yaw is the heading of body x, clockwise from north seen from above.
//   Quaternion q_n_b: Hamilton, Eigen's convention, q_n_b.toRotationMatrix()
//          == C_n_b.
//   A level IMU with z down reads f_b = [0, 0, -g] (specific force points up).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace ratebench {

struct EulerZyx {
  double roll_rad = 0.0;   // phi, about body x
  double pitch_rad = 0.0;  // theta, about the once-rotated y
  double yaw_rad = 0.0;    // psi, heading of body x
};

inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

inline Eigen::Matrix3d rot_x(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
inline Eigen::Matrix3d rot_y(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
inline Eigen::Matrix3d rot_z(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

inline Eigen::Matrix3d dcm_from_euler(const EulerZyx& e) {
  return rot_z(e.yaw_rad) * rot_y(e.pitch_rad) * rot_x(e.roll_rad);
}

// Inverse of dcm_from_euler; pitch in [-pi/2, pi/2], roll and yaw in (-pi, pi].
inline EulerZyx euler_from_dcm(const Eigen::Matrix3d& C_n_b) {
  EulerZyx e;
  e.roll_rad = std::atan2(C_n_b(2, 1), C_n_b(2, 2));
  e.pitch_rad = -std::asin(std::clamp(C_n_b(2, 0), -1.0, 1.0));
  e.yaw_rad = std::atan2(C_n_b(1, 0), C_n_b(0, 0));
  return e;
}

inline Eigen::Quaterniond quat_from_dcm(const Eigen::Matrix3d& C_n_b) { return Eigen::Quaterniond(C_n_b).normalized(); }

// Nearest rotation matrix (removes the drift of integrated DCMs).
inline Eigen::Matrix3d orthonormalize(const Eigen::Matrix3d& C) { return quat_from_dcm(C).toRotationMatrix(); }

// Wraps an angle into [0, 2 pi): headings as a technician reads them.
inline double wrap_two_pi(double a) {
  constexpr double k2Pi = 2.0 * std::numbers::pi;
  a = std::fmod(a, k2Pi);
  if (a < 0.0) a += k2Pi;
  return a < k2Pi ? a : 0.0;  // -1e-17 + 2 pi rounds to 2 pi itself: that is north, 0
}

// Wraps an angle into (-pi, pi]: differences between angles.
inline double wrap_pi(double a) {
  constexpr double kPi = std::numbers::pi;
  a = wrap_two_pi(a + kPi) - kPi;
  return a == -kPi ? kPi : a;
}

}  // namespace ratebench
