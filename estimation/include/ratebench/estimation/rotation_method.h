#pragma once
// The paper's closed-form rotation method (Section 4), corrected and
// tilt-compensated, and a generalised least-squares version of the same
// model over every static period and every turn of the log, with a
// calibrated chi-square test that decides whether the log is usable.
//
// Model. The IMU rests in K >= 2 static periods (k = 1..K) and turns about
// the vertical between them: period k has heading psi_k = psi_1 + alpha_1 +
// ... + alpha_{k-1}. Its gyro mean is
//   omega_k = C_b_l,k u(psi_k) + b + d_k + w_k,  u(psi) = [W cos psi, -W sin psi, -Omega sin L]
// with W = Omega cos L, C_b_l,k the tilt of period k from its accelerometers,
// b the gyro bias, d_k the mean of the bias drift over the period (relative to
// its mean over all periods, weighted by their length, so that b is the bias
// averaged over the static data) and w_k the white noise's mean.
//
// Closed form (the first turn of min_turn or more; kept for reference). The
// paper takes C_b_l = I; at 0.3 deg of tilt that leaks about 0.05 deg/h of the
// vertical earth rate into the horizontal biases, so each period is
// tilt-compensated: omega'_i = omega_i - (C_b_l,i - I) u(psi_i), iterated.
// With a = (omega'_x2 - omega'_x1) / W, b = (omega'_y2 - omega'_y1) / W:
//   a = -2 sin(psi + alpha/2) sin(alpha/2),  b = -2 cos(psi + alpha/2) sin(alpha/2)   (Eq. 19)
//   c = psi + alpha/2 = atan2(-a / s, -b / s),  s = sin(alpha/2)        (Eq. 20 with its quadrant)
//   sin(alpha/2) = a / (-2 sin c)                                        (Eq. 21: the paper drops the 2)
// |sin(alpha/2)| = sqrt(a^2 + b^2) / 2 fixes |alpha| up to the branch, which
// the integrated turn angle decides. The paper's checks (Eq. 22), reported:
//   A  turn angle from the closed form,   B  turn angle from integrating the gyros
//   C  azimuth from the x equation alone, D  from the y equation alone, both
//      with the turn B (with c from both equations C and D agree identically)
// rotation_ok / azimuth_ok compare them with a fixed threshold (5 deg in the
// paper). They are NOT the usability decision: C and D are ill-conditioned
// (C from the x equation alone, D from y alone) and |A - B| degrades near
// 180 deg, so their false-alarm rate changes with noise, heading and turn.
//
// Least squares (the estimate, with covariance). Parameters psi_1, the turns
// alpha_1..alpha_{K-1}, b (3) and the z gyro's scale-factor error s.
// Residuals, each whitened by its covariance:
//   - the 3K static means against the model above. Their covariance, per
//     axis (axes independent), is diag(sigma_w,k^2) + P G P': sigma_w,k the
//     white noise's sigma of the period's mean (N / sqrt(T_k) with a given N,
//     else the period's own batch-means sigma), G the drift's covariance of the
//     period means and P = I - 1 w' (w_k = T_k / sum T) the projection that
//     makes d_k relative. G comes from the phase's generalised covariance
//     Gamma of the drift model: the mean over [s, e] is (x(e) - x(s)) / T, so
//       G_jk = (Gamma(e_j - e_k) - Gamma(e_j - s_k) - Gamma(s_j - e_k) + Gamma(s_j - s_k)) / (T_j T_k)
//     with Gamma = K^2 |t|^3 / 12 (rate random walk K), B^2 t^2 ln|t| / (2 pi)
//     (bias instability B, flicker) and -sigma^2 tau^2 (|t|/tau - 1 + e^(-|t|/tau))
//     (Gauss-Markov sigma, tau). P G P' is a proper covariance (only
//     differences of the drift enter).
//   - each turn integrated from the gyros, B_j = (1 + s) alpha_j + e_j:
//     sigma_e^2 = N_z^2 T_j + (sigma_bz T_j)^2 over the motion's T_j seconds.
//   - the prior s = 0 +- scale_factor_sigma (the gyro's scale is not known to
//     better; a unit outside it fails the test, as it should: its integrated
//     turns are not what was assumed).
//   - with the table's encoder (table_deg), each turn E_j = alpha_j: the
//     difference of the period medians of table_deg, sigma the readings' spread
//     in the two periods and table_sigma_rad (the encoder's accuracy).
// Solved by Gauss-Newton from the closed form, the turns integrated again
// with the fitted bias and heading.
//
// The test. At the solution chi2 = sum of squared whitened residuals has
//   dof = 3K + (K - 1) + 1 + E - (K + 4) = 3K - 4 + E
// degrees of freedom (E the turns with an encoder angle): 2 for one turn
// without encoder (the z gyro's change, and the turn from the static means
// against the integrated turn), 3 with. usable when P(chi2_dof > chi2) >=
// false_alarm (1 % by default), i.e. good logs fail 1 % of the time. What it
// can and cannot see:
//   - a bias jump along z or along the chord u(psi_2) - u(psi_1) between
//     two periods (it changes the turn the statics imply);
//   - with two periods, a horizontal jump perpendicular to the chord is
//     invisible: it turns the chord, which moves psi and b, never the
//     residuals (first order). Three or more periods see it.
//
// Noise. The white noise comes from the data unless given. The drift between
// the periods cannot be measured within periods a few minutes long (its
// Allan variance at T/3 scatters more than the white noise's): it comes from
// the given figures (noise), else from an Allan fit (fit_noise_terms) of the
// pooled static periods when that resolves K's or B's variance to 5 sigma
// (the coefficient to 10 sigma of itself);
// otherwise it is left out and drift_source says so. Left out, the test is
// calibrated for units whose drift over the periods is below their white
// noise over them (navigation and tactical grade over 3-5 min periods); a
// MEMS unit needs its figures (from analyze allan / gm on a long record).
//
// Limits. The azimuth floor for a turn alpha with static times T1, T2 and
// angle random walk N:
//   sigma_psi >= N sqrt(1/T1 + 1/T2) / (2 |sin(alpha/2)| Omega cos L)
// (equal to the bias-known floor N / (sqrt(T) Omega cos L) for alpha = 180
// deg). A turn near a full revolution leaves bias and azimuth unobservable.

#include <Eigen/Core>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"
#include "ratebench/estimation/static_detection.h"

namespace ratebench::estimation {

// Gyro noise figures, per axis, SI. NaN (the default) = not given.
struct RotationNoise {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  Eigen::Vector3d white_radpsqrts = Eigen::Vector3d::Constant(kNone);           // N, angle random walk
  Eigen::Vector3d rate_random_walk_radpsps = Eigen::Vector3d::Constant(kNone);  // K, rad/s/sqrt(s)
  Eigen::Vector3d bias_instability_radps = Eigen::Vector3d::Constant(kNone);    // B (flicker)
  Eigen::Vector3d gm_sigma_radps = Eigen::Vector3d::Constant(kNone);            // Gauss-Markov drift
  Eigen::Vector3d gm_tau_s = Eigen::Vector3d::Constant(kNone);
  bool drift_given() const;
};

struct RotationOptions {
  double lat_rad = 0.0;
  double check_threshold_rad = 0.08726646259971647;  // 5 deg, the paper's Eq. 22 (reference checks)
  double min_turn_rad = 0.5235987755982988;          // 30 deg: the log needs one turn this large
  double scale_factor_sigma = 1e-3;                  // z gyro scale uncertainty (prior on s)
  double table_sigma_rad = 1.7453292519943295e-5;    // 0.001 deg: the table encoder's accuracy
  double false_alarm = 0.01;                         // of the chi-square test
  RotationNoise noise;
  StaticDetectionOptions detection;
  bool IsValid(std::string* why) const;
};

struct RotationChecks {
  double A_rad = 0.0, B_rad = 0.0, C_rad = 0.0, D_rad = 0.0;
  double threshold_rad = 0.0;
  bool rotation_ok = false;           // |A - B| < threshold
  bool azimuth_ok = false;            // |C - D| < threshold
  double z_change_radps = 0.0;        // z gyro after minus before (tilt-compensated)
  double sigma_z_change_radps = 0.0;  // white noise and drift between the two periods
  bool z_ok = false;                  // |z change| < 3 sigma
  // Eq. 22's two differences, each the shorter way round the circle.
  double rotation_gap_rad() const;  // |A - B|
  double azimuth_gap_rad() const;   // |C - D|
};

// The calibrated test of the least-squares residuals.
struct RotationTest {
  double chi2 = 0.0;
  int dof = 0;
  double p_value = 1.0;      // P(chi2_dof > chi2)
  double false_alarm = 0.0;  // the rate good logs fail at
  double chi2_limit = 0.0;   // the chi-square quantile at 1 - false_alarm
  bool usable = false;       // p_value >= false_alarm
  std::string drift_source;  // "given", "data", or "none: ..." (why it was left out)
  std::string white_source;  // "given" or "data"
};

struct RotationEstimate {
  double azimuth_rad = 0.0;   // heading of body x before the turn, [0, 2 pi)
  double rotation_rad = 0.0;  // signed turn, right-handed about down (clockwise seen from above)
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();
  double sigma_azimuth_rad = 0.0;
  double sigma_rotation_rad = 0.0;
  Eigen::Vector3d sigma_gyro_bias_radps = Eigen::Vector3d::Zero();
};

struct RotationPeriod {
  Interval interval;
  double roll_rad = 0.0, pitch_rad = 0.0;
  Eigen::Vector3d gyro_mean_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma_white_radps = Eigen::Vector3d::Zero();  // white noise's sigma of the mean
  double heading_rad = 0.0;                                     // fitted, [0, 2 pi)
  Eigen::Vector3d residual_radps = Eigen::Vector3d::Zero();     // mean minus the fitted model
  bool has_table = false;
  double table_rad = 0.0;  // the encoder angle (median over the period)
};

struct RotationTurn {
  double integrated_rad = 0.0, sigma_integrated_rad = 0.0;  // B: the gyros over the motion
  bool has_table = false;
  double table_rad = 0.0, sigma_table_rad = 0.0;  // E: the encoder's difference
  double fitted_rad = 0.0, sigma_fitted_rad = 0.0;
  double duration_s = 0.0;
};

struct RotationResult {
  RotationEstimate least_squares;  // the recommended estimate, with sigmas
  RotationEstimate closed_form;    // the paper's method (corrected) on the first turn; no sigmas
  RotationChecks checks;           // the paper's Eq. 22 on that turn, for reference
  RotationTest test;               // decides usable
  Interval before, after;          // the static periods of the closed form's turn
  double roll_before_rad = 0.0, pitch_before_rad = 0.0;
  double roll_after_rad = 0.0, pitch_after_rad = 0.0;
  double azimuth_floor_rad = 0.0;  // the white-noise limit above, for the closed form's turn
  std::vector<RotationPeriod> periods;
  std::vector<RotationTurn> turns;                                  // turns[j] between periods[j] and periods[j + 1]
  double scale_factor_error = 0.0, sigma_scale_factor_error = 0.0;  // s
  // The drift's sigma of the change between the closed form's two periods (per axis).
  Eigen::Vector3d sigma_drift_change_radps = Eigen::Vector3d::Zero();
  bool table_reversed = false;  // table_deg turned the other way round from the gyros (negated)
};

// Every static period and every turn between them. table_deg (optional, the
// CSV column, deg) is the table's encoder angle at each sample; empty: none.
// The azimuth is that of the first period (before the first turn).
Result<RotationResult> rotation_method(std::span<const ImuSample> samples, const RotationOptions& options,
                                       std::span<const double> table_deg = {});

// Drift covariance of the means over the periods [start_s[k], end_s[k]] of
// one axis (the generalised covariance G above, before projection), from
// the figures on axis `axis`. Exposed for tests.
Eigen::MatrixXd drift_mean_covariance(const std::vector<double>& start_s, const std::vector<double>& end_s,
                                      const RotationNoise& noise, int axis);

}  // namespace ratebench::estimation
