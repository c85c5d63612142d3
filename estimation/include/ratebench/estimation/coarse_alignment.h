#pragma once
// Coarse alignment of a stationary IMU from the means of its sensors.
//
// Leveling: a stationary IMU reads f_b = -C_b_n g_n, so with the ZYX
// convention of core/attitude.h
//   roll  = atan2(-f_y, -f_z),   pitch = atan2(f_x, sqrt(f_y^2 + f_z^2)).
// Analytic gyrocompassing: the leveled gyro mean omega_l = Ry(pitch) Rx(roll)
// omega_b equals Rz(yaw)^T omega_ie_n = Omega [cos L cos yaw, -cos L sin yaw,
// -sin L], so yaw = atan2(-omega_l.y, omega_l.x).
//
// Errors (docs/estimation.md): an accelerometer bias b tilts by b / g; an east
// gyro bias eps_E turns the azimuth by eps_E / (Omega cos L). The sigmas
// reported here are the white-noise part (the sample spread over sqrt(n))
// plus, when given, the bias priors in quadrature.

#include <Eigen/Core>
#include <span>
#include <string>

#include "ratebench/core/attitude.h"
#include "ratebench/core/samples.h"

namespace ratebench::estimation {

struct CoarseAlignmentOptions {
  double lat_rad = 0.0;
  double accel_bias_sigma_mps2 = 0.0;  // prior 1-sigma of uncompensated accel bias
  double gyro_bias_sigma_radps = 0.0;  // prior 1-sigma of uncompensated gyro bias
  bool IsValid(std::string* why) const;
};

struct CoarseAlignment {
  EulerZyx euler;             // attitude of the IMU (C_n_b)
  Eigen::Vector3d sigma_rad;  // 1-sigma of roll, pitch, yaw
  Eigen::Matrix3d C_n_b;
  Eigen::Vector3d mean_f_b_mps2;
  Eigen::Vector3d mean_omega_b_radps;
  size_t samples = 0;
};

// Roll and pitch only (yaw 0): needs accelerometers alone.
struct Leveling {
  double roll_rad = 0.0;
  double pitch_rad = 0.0;
  double sigma_roll_rad = 0.0;
  double sigma_pitch_rad = 0.0;
};
Leveling level_from_accel(const Eigen::Vector3d& mean_f_b_mps2, const Eigen::Vector3d& sigma_mean_f_b_mps2);

// Yaw from a leveled gyro mean; sigma from the horizontal gyro sigma.
double gyrocompass_yaw(const Leveling& level, const Eigen::Vector3d& mean_omega_b_radps);

CoarseAlignment coarse_align(std::span<const ImuSample> samples, const CoarseAlignmentOptions& options);

}  // namespace ratebench::estimation
