#pragma once
// The paper's closed-form rotation method (Section 4), corrected and
// tilt-compensated, and a least-squares version of the same model.
//
// Model. Between two static periods the IMU turns by alpha about the
// vertical. In period i (heading psi_i, psi_2 = psi_1 + alpha) the gyro mean is
//   omega_i = C_b_l,i u(psi_i) + b,  u(psi) = [W cos psi, -W sin psi, -Omega sin L]
// with W = Omega cos L, C_b_l,i the tilt of period i from its accelerometers,
// b the gyro bias. The paper takes C_b_l = I; at 0.3 deg of tilt that leaks
// about 0.05 deg/h of the vertical earth rate into the horizontal biases, so
// here each period is tilt-compensated: omega'_i = omega_i - (C_b_l,i - I) u(psi_i)
// = u(psi_i) + b, iterated with the current psi (three passes converge).
//
// Closed form. With a = (omega'_x2 - omega'_x1) / W, b = (omega'_y2 - omega'_y1) / W:
//   a = -2 sin(psi + alpha/2) sin(alpha/2),  b = -2 cos(psi + alpha/2) sin(alpha/2)   (Eq. 19)
//   c = psi + alpha/2 = atan2(-a / s, -b / s),  s = sin(alpha/2)        (Eq. 20 with its quadrant)
//   sin(alpha/2) = a / (-2 sin c)                                        (Eq. 21: the paper drops the 2)
// |sin(alpha/2)| = sqrt(a^2 + b^2) / 2 fixes |alpha| up to the branch, which
// the integrated turn angle decides. The paper's checks (Eq. 22):
//   A  turn angle from the closed form,   B  turn angle from integrating the gyros
//   C  azimuth from the x equation alone, D  from the y equation alone, both
//      with the turn B (with c from both equations, as Eq. 20 takes it, C and
//      D would agree identically and the check would test nothing)
// usable when |A - B| < threshold and |C - D| < threshold (5 deg in the paper);
// condition 3, the z gyro unchanged by the turn, is checked against 3 sigma.
// Biases then follow from Eq. 15 (x, y) and Eq. 14 (z), averaged over both periods.
//
// B integrates the gyros over the turn relative to NED (bias and earth rate
// removed, attitude propagated from the leveled start), projected on the
// vertical, so it is unwrapped and tilt-correct.
//
// Least squares (Ceres): parameters psi_1, alpha, b; residuals the six static
// means (weighted by their batch-means sigma) and B as a prior on alpha. It
// uses every component, reaches the white-noise limit and reports covariance.
// The limit for a turn alpha with static times T1, T2 and angle random walk N:
//   sigma_psi >= N sqrt(1/T1 + 1/T2) / (2 |sin(alpha/2)| Omega cos L)
// (equal to the bias-known floor N / (sqrt(T) Omega cos L) for alpha = 180 deg).

#include <Eigen/Core>
#include <span>
#include <string>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"
#include "ratebench/estimation/static_detection.h"

namespace ratebench::estimation {

struct RotationOptions {
  double lat_rad = 0.0;
  double check_threshold_rad = 0.08726646259971647;  // 5 deg, the paper's Eq. 22
  double min_turn_rad = 0.5235987755982988;          // 30 deg: below it the method is blind
  double scale_factor_sigma = 1e-3;                  // gyro scale uncertainty in the prior on alpha
  StaticDetectionOptions detection;
  bool IsValid(std::string* why) const;
};

struct RotationChecks {
  double A_rad = 0.0, B_rad = 0.0, C_rad = 0.0, D_rad = 0.0;
  double threshold_rad = 0.0;
  bool rotation_ok = false;     // |A - B| < threshold
  bool azimuth_ok = false;      // |C - D| < threshold
  double z_change_radps = 0.0;  // z gyro after minus before (tilt-compensated)
  double sigma_z_change_radps = 0.0;
  bool z_ok = false;  // |z change| < 3 sigma
  // Eq. 22's two differences, each the shorter way round the circle.
  double rotation_gap_rad() const;  // |A - B|
  double azimuth_gap_rad() const;   // |C - D|
};

struct RotationEstimate {
  double azimuth_rad = 0.0;   // heading of body x before the turn, [0, 2 pi)
  double rotation_rad = 0.0;  // signed turn, right-handed about down (clockwise seen from above)
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();
  double sigma_azimuth_rad = 0.0;
  double sigma_rotation_rad = 0.0;
  Eigen::Vector3d sigma_gyro_bias_radps = Eigen::Vector3d::Zero();
};

struct RotationResult {
  RotationEstimate least_squares;  // the recommended estimate, with sigmas
  RotationEstimate closed_form;    // the paper's method (corrected); no sigmas
  RotationChecks checks;
  Interval before, after;  // the static periods used
  double roll_before_rad = 0.0, pitch_before_rad = 0.0;
  double roll_after_rad = 0.0, pitch_after_rad = 0.0;
  double azimuth_floor_rad = 0.0;  // the white-noise limit above, from the data's own noise
};

// Finds the first turn between two static periods and applies both methods.
Result<RotationResult> rotation_method(std::span<const ImuSample> samples, const RotationOptions& options);

}  // namespace ratebench::estimation
