#pragma once
// Fine alignment: the paper's 15-state error-state Kalman filter (Eqs. 1-10)
// with RK4 attitude propagation, a leveling then a gyrocompassing phase, an
// adaptive (Sage-Husa) measurement covariance and a Rauch-Tung-Striebel
// smoother.
//
// Nominal solution. C_n_b is propagated over every IMU sample with RK4 on
//   dC_n_b/dt = C_n_b [omega_ib_b x] - [omega_in_n x] C_n_b        (Eq. 1)
// and the velocity integrates the specific force, v += (C_n_b f_b + g_n) dt (Eq. 9).
//
// Error states (computed = (I - [eps x]) true for the attitude):
//   x = [V_N V_E | eps_N eps_E eps_D | b_ax b_ay b_gx b_gy b_gz | m_ax m_ay m_gx m_gy m_gz]
// with biases b (random constants) and first-order Gauss-Markov drifts m
// (time constants tau, Eq. 5). Dynamics (Eqs. 3-4, derived afresh):
//   dV_N = 2 w_D V_E + g eps_E + (C (b_a + m_a))_N
//   dV_E = -2 w_D V_N - g eps_N + (C (b_a + m_a))_E
//   d eps = -[w_in x] eps - C (b_g + m_g)   (plus the V / R transport terms)
// Measurements, once per step (Eqs. 8-10): the integrated velocity (true
// velocity zero) and the gyro-derived rate error
//   dw_n = w_in_n - C_n_b mean(omega_b) = eps x w_ie_n - C (b_g + m_g) + noise.
// The paper's Eq. 8 leaves the gyro bias out of the rate measurement and has
// the opposite sign in its last row; both follow from the derivation above.
// The rate measurement's noise is the same gyro noise that drives eps over
// the step, so the filter carries their cross-covariance S = N^2 I (exact
// correlated-noise update, Joseph form) instead of pretending they are
// independent.
//
// Initial covariance. The coarse alignment that starts the filter absorbs the
// biases (it levels to the biased accelerometers and gyrocompasses with the
// biased gyros), so the initial attitude error is correlated with the bias
// states; P0 carries that correlation, which keeps the filter consistent.
//
// Phases. Leveling (the first leveling_s): the azimuth and the gyro states
// are held (consider states, zero gain); gyrocompassing: every state.
//
// Adaptive R (Sage-Husa with forgetting b): R_k = (1 - d) R + d (nu nu^T -
// H P- H^T - H S - S^T H^T), d = (1 - b) / (1 - b^k), on the diagonal only,
// each term clamped to [0.01, 100] x its initial value, so R stays symmetric
// positive definite (docs/estimation.md). The rate rows adapt upwards only:
// their white part is the gyro noise shared with the attitude propagation,
// and below it the joint covariance [P S; S^T R] would be indefinite.
//
// Smoother. RTS over the filter steps with the resets accounted for: solves
// (never inverts) with the stored priors, symmetrises every covariance.

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "ratebench/core/attitude.h"
#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"

namespace ratebench::estimation {

inline constexpr int kAlignStates = 15;
using AlignVector = Eigen::Matrix<double, kAlignStates, 1>;
using AlignMatrix = Eigen::Matrix<double, kAlignStates, kAlignStates>;

struct FineAlignmentOptions {
  double lat_rad = 0.0;
  double g_mps2 = 9.80665;
  double step_s = 1.0;       // filter update interval (IMU samples are integrated over it)
  double coarse_s = 10.0;    // data used by the coarse alignment that starts the filter
  double leveling_s = 30.0;  // leveling phase; then gyrocompassing
  // Sensor noise: 0 = estimated from the data (first differences).
  double gyro_arw_radpsqrts = 0.0;
  double accel_vrw_mpspsqrts = 0.0;
  // Priors (1-sigma) of the turn-on biases and the Gauss-Markov drifts.
  double gyro_bias_sigma_radps = 4.84813681109536e-06;  // 1 deg/h
  double accel_bias_sigma_mps2 = 2.94e-3;               // 300 micro-g
  double gyro_gm_sigma_radps = 2.4e-7;                  // 0.05 deg/h
  double accel_gm_sigma_mps2 = 2e-4;                    // 20 micro-g
  double gyro_gm_tau_s = 750.0;                         // the paper's values for its DMARS-I-N
  double accel_gm_tau_s = 300.0;
  double velocity_noise_mps = 1e-3;  // the zero-velocity measurement: base sway
  bool adaptive = true;
  double forgetting = 0.98;
  bool smooth = true;
  bool IsValid(std::string* why) const;
};

struct AlignmentPoint {
  double t_s = 0.0;
  EulerZyx filtered;
  Eigen::Vector3d sigma_filtered_rad = Eigen::Vector3d::Zero();  // roll, pitch, yaw
  EulerZyx smoothed;
  Eigen::Vector3d sigma_smoothed_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();  // filtered b_g + m_g
};

struct FineAlignmentResult {
  EulerZyx euler;             // at the last sample
  Eigen::Vector3d sigma_rad;  // roll, pitch, yaw 1-sigma at the last sample
  Eigen::Matrix3d C_n_b;
  EulerZyx initial_smoothed;  // at the first step, from the smoother
  Eigen::Vector3d sigma_initial_smoothed_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_gyro_bias_radps = Eigen::Vector3d::Zero();
  Eigen::Vector2d accel_bias_mps2 = Eigen::Vector2d::Zero();
  double gyro_arw_radpsqrts = 0.0;  // the noise the filter used
  double accel_vrw_mpspsqrts = 0.0;
  Eigen::Matrix<double, 5, 1> R_final_diag;  // the adapted measurement covariance
  std::vector<AlignmentPoint> history;       // one point per filter step
  bool gyrocompass_feasible = true;          // false when the coarse azimuth sigma exceeds 20 deg
};

Result<FineAlignmentResult> fine_align(std::span<const ImuSample> samples, const FineAlignmentOptions& options);

}  // namespace ratebench::estimation
