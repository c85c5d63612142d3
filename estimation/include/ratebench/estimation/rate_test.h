#pragma once
// The rate test (IEEE Std 1293 / 528 terms, per axis): the table turns at
// several constant rates, clockwise and counter-clockwise, about one body
// axis at a time, and the gyro of that axis is fitted with
//   y_i = b + S x_i + a |x_i| + r_i,   x_i = w_table,i + w_earth
// x_i the input rate about the body axis: the table's measured rate (the
// commanded one when the table reports none) plus the earth's rate along the
// table's axis (its projection from the known orientation and the latitude;
// constant while the axis stays fixed in space). So b is the gyro's bias with
// the earth's rate removed. The scale factors for positive and negative
// inputs are K+ = S + a and K- = S - a, and the results are
//   scale factor error    k = S - 1                  (ratio; ppm = 1e6 k)
//   asymmetry             A = (K+ - K-) / S = 2 a / S (ratio)
//   nonlinearity          max_i |r_i| / (|S| max_i |x_i|): the worst residual
//                         of the fit, relative to full-scale output (ratio)
//   bias                  b (rad/s)
// The fit is the standards' least-squares line (every rate weighs the same,
// so what it estimates does not move with the noise in the sigmas); each
// rate's gyro mean carries its batch-means sigma (statistics.h), and the
// 1-sigmas propagate those through the fit, C = A X^T Sigma X A with
// A = (X^T X)^-1, as stated and not inflated by the scatter: the scatter
// beyond the sigmas is the nonlinearity itself (chi2 and its degrees of
// freedom say how much). When a sigma is unknown, one common variance comes
// from the residuals (none without a degree of freedom: NaN).
// The bias is the fit's intercept: with an even nonlinearity (x^2) it is not
// the zero-rate output.
// Nonlinearity's sigma is that of the worst residual, sqrt(((I - H) Sigma (I - H))_jj),
// relative to full scale: a first-order (delta-method) sigma that holds when
// the worst rate stands out of the noise; at the noise the max of |r_i| is
// biased upward (about the expected maximum of the |r_i| / sigma_i).
// Asymmetry needs both signs of rate, nonlinearity a degree of freedom left
// after the fit (three distinct rates with one sign, four with both): what
// the data cannot determine is NaN with a reason, never 0.
//
// Noise of each rate's mean, besides the gyro's white noise (its batch-means
// sigma):
//   - the table's measured rate: the mean of its readings has the 1-sigma
//     sigma_table (their scatter over sqrt(n)); it moves x_i, so y_i's
//     residual by S sigma_table (first order, S the fitted slope). Exact for
//     the readings' readout noise; for a wander of the table's rate faster
//     than its readings an upper bound (the gyro's mean shares part of it);
//   - the gyro's drift between the records: given its figures (RotationNoise,
//     the rotation method's) and each record's span, the drift's covariance
//     of the record means is drift_mean_covariance (rotation_method.h),
//     projected as there to the drift relative to its mean over the records
//     weighted by their length, P G P' with P = I - 1 w'. So b is the bias
//     averaged over the axis's records; the other outputs only see the
//     drift's differences. The records are too short (tens of seconds) to
//     resolve a drift themselves: without figures it is left out and
//     drift_source says so.
// The covariance of the means is then Sigma = diag(s_i^2 + S^2 st_i^2) + P G P'
// (with sigmas from the residuals, which hold all the scatter, neither is added).
//
// Floor: with white noise N over a dwell T per rate, sigma(S) ~ N / sqrt(T Sxx)
// (Sxx = sum (x_i - mean)^2), sigma(b) ~ N / sqrt(n T). Limits: the scale
// factor multiplying the earth rate is taken as nominal (k * 15 deg/h: 0.015
// deg/h at 1000 ppm); table rate ripple averages out only over whole
// revolutions of its period.
//
// Misalignment: the fit's S is the gyro's sensitivity to a rate about the
// table's axis, K cos(theta) with K the scale factor along the gyro's input
// axis (IEEE Std 1293 / 952) and theta the angle between that input axis and
// the table's (the gyro's own misalignment and its mounting): it falls short
// of K by K theta^2 / 2 (2 ppm at 2 mrad), which one table axis cannot see.

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <span>
#include <string>

#include "ratebench/core/result.h"
#include "ratebench/estimation/rotation_method.h"

namespace ratebench::estimation {

// A rate record's label: "rate:R" (about z, the library's first procedure)
// or "rate:A:R" with A the signed body axis the table's positive rate turns
// the IMU about (x, y, z, +x ... -z), R the commanded rate in deg/s.
struct RateLabel {
  int body_axis = 2;  // 0 x, 1 y, 2 z
  double sign = 1.0;  // +1: the table's positive rate is positive about the axis
  double rate_degps = 0.0;
};
std::optional<RateLabel> parse_rate_label(const std::string& label);
// The commanded rate of either form; nullopt for anything else.
std::optional<double> parse_rate_label_degps(const std::string& label);

// The earth's rate along a table axis, from the bench's geometry: the plate's
// attitude is C_n_plate = Rz(heading) Rx(outer) Rz(inner) (NED; axis 1 inner
// about the plate's z, axis 2 outer about the base's x; docs/simulated-lab.md,
// the base's own tilt neglected: 0.01 deg is 0.003 deg/h). Axis 1 at outer
// angle phi points along Rz(heading) [0, -sin phi, cos phi] (down at phi = 0,
// where the heading does not matter); axis 2 along [cos heading, sin heading, 0].
// nullopt when the axis has a horizontal component and the heading is not known.
std::optional<double> earth_rate_along_table_axis_radps(int table_axis, double outer_rad,
                                                        std::optional<double> heading_rad, double lat_rad);

struct RatePoint {
  double commanded_radps = 0.0;
  double measured_radps = 0.0;  // the gyro's mean output during the record
  double sigma_radps = 0.0;     // 1-sigma of that mean (<= 0 or NaN: unknown, the fit unweighted)
  // The table's measured rate about the body axis (NaN: not reported; the commanded rate is used).
  double table_radps = std::numeric_limits<double>::quiet_NaN();
  // The earth's rate along the body axis (NaN: unknown; the bias then keeps it, undetermined).
  double earth_radps = std::numeric_limits<double>::quiet_NaN();
  // 1-sigma of table_radps (NaN: taken as exact).
  double sigma_table_radps = std::numeric_limits<double>::quiet_NaN();
};

struct RateScaleFit {
  double scale_factor = 0.0, sigma_scale_factor = 0.0;  // k = S - 1 (a ratio; ppm = 1e6 k)
  double asymmetry = 0.0, sigma_asymmetry = 0.0;        // A = 2 a / S (ratio)
  double nonlinearity = 0.0, sigma_nonlinearity = 0.0;  // worst residual / full-scale output (ratio)
  double nonlinearity_at_radps = 0.0;                   // the input rate of the worst residual
  double bias_radps = 0.0, sigma_bias_radps = 0.0;      // b, earth rate removed when known
  bool earth_removed = false;
  double linearity = 0.0;         // = nonlinearity (the first version's name)
  double full_scale_radps = 0.0;  // max |x_i|
  double chi2 = 0.0;              // sum of squared normalised residuals (stated sigmas)
  int dof = 0;                    // points - parameters
  size_t points = 0;
  bool weighted = true;  // false: some sigma unknown, the sigmas from the residuals
  // "given" (the drift between the records is in the sigmas) or "none: why".
  std::string drift_source = "none: no drift figures";
  // Why a sigma or value above is NaN (empty when everything is determined).
  std::string undetermined;
};

// Needs two distinct rates or more; both signs for the asymmetry.
// drift_cov (n x n, or empty: none): the drift's covariance of the means,
// relative to their mean (P G P' above), added to the points' own sigmas.
Result<RateScaleFit> fit_rate_scale(std::span<const RatePoint> points, const Eigen::MatrixXd& drift_cov = {});

// One rate record of one axis: the gyro's samples and what the table did.
struct RateRecord {
  std::span<const double> gyro_radps;                             // the presented axis's gyro output
  double commanded_radps = 0.0;                                   // about the body axis
  double table_radps = std::numeric_limits<double>::quiet_NaN();  // measured, about the body axis
  double earth_radps = std::numeric_limits<double>::quiet_NaN();
  // 1-sigma of table_radps: its readings' scatter over sqrt(n) (NaN: exact).
  double sigma_table_radps = std::numeric_limits<double>::quiet_NaN();
  // The record's span, s on one clock (NaN: unknown; the drift is then left out).
  double t_begin_s = std::numeric_limits<double>::quiet_NaN();
  double t_end_s = std::numeric_limits<double>::quiet_NaN();
};

// Each record's mean with its batch-means sigma, then fit_rate_scale; with
// the gyro's drift figures (entry `axis` of drift, the presented axis) and
// every record's span, the drift between the records in the sigmas.
Result<RateScaleFit> rate_test_axis(std::span<const RateRecord> records, const RotationNoise& drift = {}, int axis = 0);

}  // namespace ratebench::estimation
