#pragma once
// Multi-position calibration of an IMU's triads: bias, scale factor and
// misalignment with their covariance and residuals. The calibration maps raw
// readings (any unit: SI or raw counts) to SI:
//   corrected = matrix * (raw - bias)
// (the `multipos` and `positions` contract of docs/contracts.md).
//
// (a) Orientation-free (the gravity-norm method). Static intervals are found
//     automatically. Accelerometers: in every static interval the corrected
//     specific force has norm g; the matrix is lower triangular (the body x
//     axis is the accelerometer x axis, y lies in their x-y plane: the
//     rotation the norm cannot see is fixed this way), 9 parameters: 9
//     intervals determine them, 10 (the least accepted) leave one degree
//     of freedom for the residual variance behind every sigma (12 or more
//     recommended). A sigma the data cannot determine is NaN (null in JSON),
//     never 0, with a note saying why. It starts from a
//     sphere fit, so raw units and offset biases need no initial guess.
//     Gyros (full 3x3 matrix and bias, 12 parameters, in the accelerometers'
//     frame): one weighted least squares, the likelihood of the gyro data
//     given the accelerometer calibration, with the attitude of every static
//     interval a nuisance parameter (3 each). Its up must match the
//     accelerometers' calibrated direction (sigma: the accelerometer noise
//     of the mean over g); at rest the corrected gyro must read the earth
//     rate C_n^b omega_ie^n, all three components (sigma N / sqrt(T_static));
//     the corrected gyro integrated over each motion must carry the start's
//     up, turned by the earth's rotation during the motion (exactly,
//     Rot(omega_ie^b T)), onto the end's (sigma N sqrt(T_motion)). Degrees
//     of freedom 2 motions + 2 intervals - 12. The gyro covariance carries
//     the accelerometer calibration's errors through the up directions
//     (first order), so its frame is that of the accelerometer convention,
//     errors included; those errors also leave their share of chi^2, which
//     the variance factor on the gyro noise leaves out (else they counted
//     twice). Without a latitude the earth
//     rate is unknown: the bias is the statics' mean (sigma undetermined,
//     NaN), the attitudes have no heading, the earth's turn is an error
//     budget of the motions (Omega T), 2 motions - 9 degrees of freedom.
// (b) Known orientations (IEEE 1293 multi-position and rate tests). Each
//     labelled static segment names the body axis pointing up (it reads +g);
//     the accelerometer model is linear, a weighted least squares per row
//     (each static mean weighted by its own sigma), and the 6-position
//     closed form (bias = (up + down) / 2, scale from (up - down) / 2g) runs
//     beside it. Gyros: raw = K omega + b, one weighted least squares per
//     row over static rows (rad/s: the static mean against the earth rate,
//     weighted by its white-noise sigma) and turn rows divided by nothing
//     but their own noise (rad: the integrated reading against the turn
//     angle plus the integrated earth rate, the bias column multiplied by
//     the turn time; weighted by ARW over the turn time and the turn angle's
//     uncertainty). With the heading of the first position the orientation
//     of every segment is known and the earth rate is removed for any turn
//     axis and from all three static axes. Without it (or after a remount
//     breaks the chain) the heading of each unbroken chain is a shared
//     unknown of the gyro fit (a multi-position gyrocompass: the horizontal
//     earth rate is Omega cos L (cos psi, -sin psi) in the chain's frame),
//     estimated jointly with the three rows by Gauss-Newton, so that its
//     uncertainty enters every gyro sigma and covariance; a chain whose
//     heading the data leave undetermined (sigma > 15 deg) keeps only the
//     vertical part (Omega sin L along up), the horizontal part entering the
//     weights as a variance. Turn angles come from the table's encoder (table_deg)
//     when given. Scatter beyond the noise is an extra variance per row and
//     group (static means: drift, rate units; turns: positioning, a fixture
//     face's mounting, angle units), found so that each group's chi^2 is its
//     share of the degrees of freedom (Paule-Mandel). See
//     docs/estimation.md. The classic rate-test closed form (opposite turns
//     about each axis: difference -> scale, sum -> bias) runs beside it as a
//     cross-check.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"
#include "ratebench/estimation/static_detection.h"

namespace ratebench::estimation {

struct TriadCalibration {
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();        // raw units
  Eigen::Matrix3d matrix = Eigen::Matrix3d::Identity();  // raw -> SI
  Eigen::Vector3d sigma_bias = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sigma_matrix = Eigen::Matrix3d::Zero();
  std::vector<double> residuals;  // per equation, SI (m/s^2 or rad)
  double rms_residual = 0.0;
  bool fitted = false;
  // Full covariance of p = [bias x y z, matrix row-major m00 m01 m02 m10 ..
  // m22] in the units of bias and matrix (SI for an SI log); the marginal
  // sigmas above are the square roots of its diagonal. Only where the fit
  // provides it (known orientations); NaN where undetermined.
  std::optional<Eigen::Matrix<double, 12, 12>> covariance;
  // How well the covariance itself is known, where it scales with variance
  // components estimated from the same record (known orientations: the
  // mountings' misfit, the drift's rate, the extra scatter): effective
  // degrees of freedom (Satterthwaite), infinite where nothing estimated
  // enters. A parameter's error over its sigma is then Student t with
  // dof_bias / dof_matrix degrees of freedom (an interval takes t's
  // quantile, not the normal's), and e' covariance^-1 e of the twelve is
  // 12 F(12, dof) (mean 12 dof / (dof - 2)), not chi-square(12).
  Eigen::Vector3d dof_bias = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Matrix3d dof_matrix = Eigen::Matrix3d::Constant(std::numeric_limits<double>::infinity());
  double dof = std::numeric_limits<double>::infinity();
  // The twelve in the covariance's order (bias, then the matrix row-major),
  // as written out: at most 1e6, which stands for infinite (the normal and
  // chi-square references; neither JSON nor the calibration file needs an
  // infinity then).
  std::array<double, 12> dof_params_written() const {
    std::array<double, 12> out{};
    for (int k = 0; k < 12; ++k) out[k] = std::min(k < 3 ? dof_bias[k] : dof_matrix((k - 3) / 3, (k - 3) % 3), 1e6);
    return out;
  }
  double dof_written() const { return std::min(dof, 1e6); }

  Eigen::Vector3d apply(const Eigen::Vector3d& raw) const { return matrix * (raw - bias); }
  // The sensor's errors as a technician reads them, one definition for the
  // CLI and the runner: raw = (I + K) si for a unit-scaled raw input, so
  // K = (raw_per_si matrix)^-1 - I; its diagonal is the scale factor error,
  // the rest the misalignments. To first order (K small) the sigma of K is
  // that of the matrix.
  Eigen::Matrix3d error_matrix(double raw_per_si = 1.0) const {
    return (matrix * raw_per_si).inverse() - Eigen::Matrix3d::Identity();
  }
};

struct MultiposOptions {
  double g_mps2 = 9.80665;
  std::optional<double> lat_rad;     // enables the gyro bias from the earth rate
  StaticDetectionOptions detection;  // detection.gyro_raw_per_radps also starts the gyro fit
  bool fit_gyro = true;
  bool IsValid(std::string* why) const;
};

struct MultiposResult {
  TriadCalibration accel;
  TriadCalibration gyro;
  std::vector<Interval> statics;
  size_t motions_used = 0;
  std::vector<std::string> notes;  // what limits the fit, in words
  // Degrees of freedom left for the residual variance (accelerometers:
  // intervals - 9; gyros: 2 motions + 2 intervals - 12, or 2 motions - 9
  // without a latitude), the gyro fit's weighted sum of squares (chi^2 at the
  // noise below) and the noise the weights were taken from.
  int accel_dof = 0;
  int gyro_dof = 0;
  double gyro_chi2 = std::numeric_limits<double>::quiet_NaN();
  // The part of gyro_chi2 the accelerometer calibration's errors are expected
  // to leave (they move every interval's up together; the gyro covariance
  // carries them in its own term), and the variance factor applied to the
  // gyro noise's covariance: max(1, (gyro_chi2 - gyro_chi2_accel) / dof).
  double gyro_chi2_accel = std::numeric_limits<double>::quiet_NaN();
  double gyro_variance_factor = std::numeric_limits<double>::quiet_NaN();
  double gyro_noise_radpsqrts = std::numeric_limits<double>::quiet_NaN();  // white noise N
  double accel_noise_mps2 = std::numeric_limits<double>::quiet_NaN();      // per-sample std, corrected
};

Result<MultiposResult> multipos_orientation_free(std::span<const ImuSample> samples, const MultiposOptions& options);

// A labelled segment of a known-orientation test.
struct PositionSegment {
  std::string label;
  size_t begin = 0, end = 0;  // samples [begin, end)
  enum class Kind { kStatic, kTurn } kind = Kind::kStatic;
  Eigen::Vector3d up_b = Eigen::Vector3d::Zero();  // static: the body axis that points up
  double table_deg = 0.0;                          // static: table angle, if labelled
  Eigen::Vector3d turn_axis_b = Eigen::Vector3d::Zero();
  double turn_rad = 0.0;
};

// Parses "+x", "-z@90", "rot:y:-360"; nullopt for anything else (the caller
// reports the label and where it is).
std::optional<PositionSegment> parse_position_label(const std::string& label);

struct PositionsOptions {
  double g_mps2 = 9.80665;
  std::optional<double> lat_rad;
  // Azimuth (clockwise from north) of the first labelled static position's
  // reference body axis: x, or y when x points up or down. With it every
  // segment's full orientation follows through the labelled turns, until an
  // unlabelled gap turns the unit (more than 0.5 deg) or a static label
  // disagrees with the chain.
  std::optional<double> heading_rad;
  // 1-sigma of a turn angle taken from its label (the table's positioning
  // accuracy) and of one encoder reading (table_deg; a turn differences two).
  double label_turn_sigma_rad = 0.01 * 3.14159265358979323846 / 180.0;
  double encoder_sigma_rad = 0.001 * 3.14159265358979323846 / 180.0;
  bool IsValid(std::string* why) const;
};

struct SegmentResidual {
  std::string label;
  double t_begin_s = 0.0, t_end_s = 0.0;
  Eigen::Vector3d residual = Eigen::Vector3d::Zero();  // accel m/s^2 (static) or gyro rad (turn)
};

// The heading of one unbroken orientation chain (from its first static
// position to a remount or an unlabelled motion): the azimuth of that
// position's reference body axis (x, or y when x is vertical).
struct ChainHeading {
  std::string first_label;  // the chain's first static segment
  double t_begin_s = 0.0;
  size_t segments = 0;  // labelled segments in the chain
  enum class Source { kGiven, kEstimated, kUndetermined } source = Source::kGiven;
  // Given: the option's value, sigma NaN (not estimated). Estimated: from
  // the gyro data, with its 1-sigma. Undetermined: both NaN, `why` says why.
  double heading_rad = std::numeric_limits<double>::quiet_NaN();
  double sigma_heading_rad = std::numeric_limits<double>::quiet_NaN();
  std::string why;
};

struct PositionsResult {
  TriadCalibration accel;
  TriadCalibration gyro;
  std::optional<TriadCalibration> accel_six_position;  // the closed form, when +-x, +-y, +-z are all present
  // The classic rate-test closed form for the gyros, when every axis has
  // turns both ways: per axis, the difference of the opposite turns' raw
  // angles over the difference of their true angles is the scale (bias
  // cancels), and their sum gives the bias (rate cancels). Diagonal only:
  // the formula sees no misalignment.
  std::optional<TriadCalibration> gyro_rate_test;
  std::vector<SegmentResidual> segments;
  std::vector<std::string> notes;
  // What the weights used, per axis: the gyro's white noise (rad/sqrt(s),
  // from the static segments) and the extra scatter beyond the noise found
  // per row (accel m/s^2, gyro rad/s; 0 when the noise explains the data;
  // the accelerometers' NaN when the drift's random walk takes that scatter,
  // below).
  Eigen::Vector3d gyro_arw_radpsqrts = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_extra_sigma_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_extra_sigma_radps = Eigen::Vector3d::Zero();     // the static means'
  Eigen::Vector3d gyro_turn_extra_sigma_rad = Eigen::Vector3d::Zero();  // the turns' (angle units)
  // The misfit between the mountings (orientation chains: a fixture's faces),
  // 1-sigma per axis of the small rotation that sets each off its labels,
  // rad; found from the accelerometers with two or more mountings; NaN with
  // one (a misfit of every position is a misalignment), with a note.
  double mounting_misfit_sigma_rad = std::numeric_limits<double>::quiet_NaN();
  // With 6 or more positions the scatter of the static means (about the
  // drift's trend, when fitted) is taken as a random walk of the bias (what a
  // Gauss-Markov drift looks like over minutes: positions close in time
  // share it), its density found per row by REML: accel m/s^2/sqrt(s), gyro
  // rad/s/sqrt(s); 0 when not seen, NaN when not fitted (fewer than 6
  // positions). Given here is the REML value. The accelerometer rows report
  // the covariance averaged over the rate's posterior (their static means'
  // extra sigma above is then NaN: the walk takes that scatter); the gyros
  // with estimated headings keep the covariance at this rate and their extra
  // sigma.
  Eigen::Vector3d accel_drift_walk_mps2psqrts = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_drift_walk_radpspsqrts = Eigen::Vector3d::Zero();
  // The biases' linear drift over the record (raw units per second; NaN
  // when not fitted); the biases above are at the static positions'
  // duration-weighted mean time (about the record's middle): the turn-on
  // bias plus the drift's mean over the positions.
  bool drift_fitted = false;
  Eigen::Vector3d accel_drift_mps3 = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Vector3d gyro_drift_radps2 = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  size_t turns_from_encoder = 0;         // turn angles taken from table_deg
  size_t segments_with_orientation = 0;  // segments whose full orientation was known or estimated
  std::vector<ChainHeading> headings;    // one per orientation chain (with a latitude)
};

// table_deg: the table's encoder angle per sample (deg; empty when the log
// has none); a turn's angle is then |its change| with the label's sign.
Result<PositionsResult> multipos_known_orientations(std::span<const ImuSample> samples,
                                                    std::span<const PositionSegment> segments,
                                                    const PositionsOptions& options,
                                                    std::span<const double> table_deg = {});

}  // namespace ratebench::estimation
