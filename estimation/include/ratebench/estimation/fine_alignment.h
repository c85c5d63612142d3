#pragma once
// Fine alignment: the paper's 15-state error-state Kalman filter (Eqs. 1-10)
// with RK4 attitude propagation, a leveling then a gyrocompassing phase, an
// adaptive (Sage-Husa) measurement covariance and a Rauch-Tung-Striebel
// smoother.
//
// Nominal solution. C_n_b is propagated over every IMU sample with RK4 on
//   dC_n_b/dt = C_n_b [omega_ib_b x] - [omega_ie_n x] C_n_b        (Eq. 1)
// and the velocity integrates the specific force, v += (C_n_b f_b + g_n) dt (Eq. 9).
//
// Error states (computed = (I - [eps x]) true for the attitude):
//   x = [V_N V_E | eps_N eps_E eps_D | b_ax b_ay b_gx b_gy b_gz | m_ax m_ay m_gx m_gy m_gz]
// with biases b (random constants) and first-order Gauss-Markov drifts m
// (time constants tau, Eq. 5). Dynamics (Eqs. 3-4, derived afresh):
//   dV_N = 2 w_D V_E + g eps_E       dV_E = -2 w_D V_N - g eps_N
//   d eps = -[w_ie x] eps - C (b_g + m_g)
//
// Tilt is the gravity direction. On a base that keeps one orientation, a
// horizontal accelerometer error b_h tilts the solution by b_h / g and no
// data can tell the two apart. The filter estimates the apparent tilt (the
// attitude that nulls the measured horizontal specific force: the
// maximum-likelihood gravity direction, and the one that starts navigation
// with no horizontal acceleration error), so the accelerometer bias and drift
// states (b_a, m_a) stay in the layout but are not coupled to V. What they do
// to the body's true tilt is reported apart:
//   sigma_tilt_bias_limited^2 = sigma_tilt^2 + (sigma_b^2 + var(mean of m_a over T)) / g^2
// per axis (through the leveling equations), and a north tilt error leaks
// tan L of itself into the yaw (the vertical earth rate turned into the
// east), which the yaw sigma includes.
//
// Transport terms. The paper's F has V / R terms in d eps (the transport
// rate rho = V / R); they belong to a mechanisation that turns NED with the
// computed velocity. This one turns NED with the earth rate only (a bench
// does not travel over the earth), so a velocity error does not rotate the
// attitude: the terms are left out. The V-eps loop is then two integrators
// through g with the Coriolis and earth-rate rotations, eigenvalues on the
// imaginary axis; with the paper's signs the Schuler loop had a real pole at
// +sqrt(g / R) (test NoTransportTermsSoNoUnstableLoop).
//
// Measurements, once per step (Eqs. 8-10): the integrated velocity (true
// velocity zero) and the gyro-derived rate error
//   dw_n = w_ie_n - C_n_b mean(omega_b) = eps x w_ie_n - C (b_g + m_g) + noise.
// The paper's Eq. 8 leaves the gyro bias out of the rate measurement and has
// the opposite sign in its last row; both follow from the derivation above.
// The rate measurement's noise is the same gyro noise that drives eps over
// the step, so the filter carries their cross-covariance S = N^2 I (exact
// correlated-noise update, Joseph form) instead of pretending they are
// independent.
//
// Initial covariance. The coarse alignment that starts the filter absorbs the
// gyro biases (it gyrocompasses with the biased gyros), so the initial azimuth
// error is correlated with the bias states; P0 carries that correlation,
// which keeps the filter consistent.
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
// Smoother. RTS with the correlation S and the resets accounted for
// (correlated_smoother.h, derived there): solves (never inverts), symmetrises
// every covariance. In the leveling phase the gain is a consider gain, and
// there the recursion is approximate.
//
// Limits (docs/estimation.md). Tilt: data-limited VRW / (g sqrt(T)); the body
// tilt is bias-limited, b / g. Yaw: data-limited N / (sqrt(T) omega_ie cos L);
// gyro-bias-limited, eps_E / (omega_ie cos L), with eps_E from the prior
// (gyro_bias_sigma_radps) or from biases measured before (the rotation
// method: gyro_bias_given_radps and their sigmas; the filter subtracts them
// from every sample).
//
// Base. kStatic: coarse alignment from the means; the rate measurement is
// used whenever a step is at rest. kDisturbed (sway, vibration, people
// walking): inertial-frame coarse alignment (coarse_alignment.h) over
// disturbed_coarse_s, then the same filter without the rate measurement (the
// mean rate over a step of a swaying base is not the earth rate): attitude
// propagated with the gyros, the zero-velocity measurement (the base does not
// travel). kAuto decides from the data (disturbance_ratio).
//
// Every factorisation is checked; a non-finite state or covariance ends in
// an error that says where.

#include <Eigen/Core>
#include <optional>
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

enum class AlignBase { kAuto, kStatic, kDisturbed };
const char* align_base_name(AlignBase b);  // "auto", "static", "disturbed"

// The variance of each channel's samples over its white-noise variance (half
// the variance of the first differences), the largest axis of each triad:
// [gyro, accel]. A still base gives about 1 (drift adds little at the sample
// rate); 0.1 deg of sway at 1 Hz gives hundreds on a tactical gyro.
Eigen::Vector2d disturbance_ratio(std::span<const ImuSample> samples);
inline constexpr double kDisturbanceRatio = 4.0;  // above it (either triad) the base is disturbed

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
  AlignBase base = AlignBase::kAuto;
  double disturbed_coarse_s = 60.0;  // inertial-frame coarse alignment on a disturbed base
  // Gyro biases measured beforehand (the rotation method), rad/s, with their
  // 1-sigma: subtracted from every sample; their sigmas are the prior of the
  // residual bias (instead of gyro_bias_sigma_radps).
  std::optional<Eigen::Vector3d> gyro_bias_given_radps;
  Eigen::Vector3d gyro_bias_given_sigma_radps = Eigen::Vector3d::Zero();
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
  Eigen::Vector3d sigma_rad;  // roll, pitch (of the gravity direction), yaw: 1-sigma at the last sample
  Eigen::Matrix3d C_n_b;
  // From the smoother, at its first step: the first after leveling (whose
  // held gain the smoother cannot take; history keeps the filtered estimate
  // over the leveling steps).
  EulerZyx initial_smoothed;
  Eigen::Vector3d sigma_initial_smoothed_rad = Eigen::Vector3d::Zero();
  double initial_smoothed_t_s = 0.0;
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();  // total: given + estimated
  Eigen::Vector3d sigma_gyro_bias_radps = Eigen::Vector3d::Zero();
  Eigen::Vector2d accel_bias_mps2 = Eigen::Vector2d::Zero();  // not estimable here (see above): 0
  double gyro_arw_radpsqrts = 0.0;                            // the noise the filter used
  double accel_vrw_mpspsqrts = 0.0;
  Eigen::Matrix<double, 5, 1> R_final_diag;  // the adapted measurement covariance
  std::vector<AlignmentPoint> history;       // one point per filter step
  // From the data: the white-noise yaw floor under 20 deg and (static base)
  // the measured horizontal earth rate of the right size, within 35 % + 3
  // sigma (an error that large along east would turn the azimuth 20 deg).
  bool gyrocompass_feasible = true;
  std::string feasibility_reason;  // why not, when not
  // Floors (docs/estimation.md).
  double tilt_floor_rad = 0.0;                                            // VRW / (g sqrt(T))
  Eigen::Vector2d sigma_tilt_bias_limited_rad = Eigen::Vector2d::Zero();  // roll, pitch of the body
  double sigma_yaw_data_limited_rad = 0.0;                                // N / (sqrt(T) omega_ie cos L)
  double sigma_yaw_bias_limited_rad = 0.0;  // east gyro bias + drift sigma / (omega_ie cos L)
  std::string yaw_limited_by;               // "data" or "gyro_bias_prior"
  double yaw_floor_rad = 0.0;               // the larger of the two
  bool gyro_bias_given = false;
  AlignBase base = AlignBase::kStatic;                          // the one used
  bool base_detected = false;                                   // chosen by kAuto
  Eigen::Vector2d disturbance_ratio = Eigen::Vector2d::Zero();  // [gyro, accel]
};

// The error-state dynamics (continuous time) at attitude C_n_b.
AlignMatrix fine_alignment_dynamics(const Eigen::Matrix3d& C_n_b, const FineAlignmentOptions& options);

Result<FineAlignmentResult> fine_align(std::span<const ImuSample> samples, const FineAlignmentOptions& options);

}  // namespace ratebench::estimation
