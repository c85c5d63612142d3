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
//     Gyros: the corrected gyro integrated over each motion must carry the
//     calibrated gravity direction of one static interval onto that of the
//     next (full 3x3 matrix, 9 parameters); the bias comes from the static
//     intervals, where the corrected gyro must read the earth rate: its norm
//     Omega and its component Omega sin L along "up" (with the latitude).
// (b) Known orientations (IEEE 1293 multi-position and rate tests). Each
//     labelled static segment names the body axis pointing up (it reads +g);
//     the accelerometer model is linear, so the least squares is exact and
//     the 6-position closed form (bias = (up + down) / 2, scale from
//     (up - down) / 2g) runs beside it. Turn segments ("rot:x:-360") give the
//     gyro matrix from integrated angles (the earth rate along a vertical
//     turn axis, Omega sin L, is removed); the gyro bias comes from the
//     up-axis readings of the static positions, which see +-Omega sin L.
//     The classic rate-test closed form (opposite turns about each axis:
//     difference -> scale, sum -> bias) runs beside it as a cross-check.

#include <Eigen/Core>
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
  bool IsValid(std::string* why) const;
};

struct SegmentResidual {
  std::string label;
  double t_begin_s = 0.0, t_end_s = 0.0;
  Eigen::Vector3d residual = Eigen::Vector3d::Zero();  // accel m/s^2 (static) or gyro rad (turn)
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
};

Result<PositionsResult> multipos_known_orientations(std::span<const ImuSample> samples,
                                                    std::span<const PositionSegment> segments,
                                                    const PositionsOptions& options);

}  // namespace ratebench::estimation
