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
#include "ratebench/core/result.h"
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

// Inertial-frame coarse alignment, for a base that sways or vibrates (the
// means of a moving IMU do not point at gravity and the earth rate).
// Frames: b0 = the body at the first sample, n0 = NED at the first sample,
// both frozen in inertial space. The gyros give C_b0_b(t) (integrated from
// the start, rotation-vector steps); the earth's rotation gives
// C_n0_n(t) = exp([w_ie_n x] t) (NED turns with the earth at w_ie_n). On a
// base that only rotates (or vibrates about a fixed point), the specific
// force is -g in NED, so
//   v_n0(t) = int_0^t C_n0_n f_n = (t I + (1 - cos Wt)/W^2 [w x] + (Wt - sin Wt)/W^3 [w x]^2) f_n
//   v_b0(t) = int_0^t C_b0_b f_b,       v_n0(t) = C_n0_b0 v_b0(t)
// (integrating the specific force averages the sway and vibration out). The
// constant C_n0_b0 = C_n_b(t0) is the Wahba solution (SVD) over every sample;
// gravity's apparent turn about the earth axis gives the azimuth. At the end:
//   C_n_b(T) = C_n0_n(T)^T C_n0_b0 C_b0_b(T).
// Its error is of the order of the static gyrocompass's: an east gyro bias
// turns the azimuth by eps_E / (omega_ie cos L), white gyro noise gives a few
// times N / (sqrt(T) omega_ie cos L); lever-arm accelerations of the sway
// that do not average out over T bias it.
struct InertialFrameAlignment {
  Eigen::Matrix3d C_n_b;        // at the last sample
  Eigen::Matrix3d C_n_b_start;  // at the first sample
};
Result<InertialFrameAlignment> inertial_frame_align(std::span<const ImuSample> samples, double lat_rad, double g_mps2);

}  // namespace ratebench::estimation
