#pragma once
// The rate test: the table turns at several commanded rates about the IMU's
// z axis and the gyro's mean rate at each is fitted with a line,
//   omega_measured = (1 + k) omega_commanded + b,
// k the scale-factor error, b the bias. Each rate's mean carries its own
// batch-means sigma (statistics.h), so the fit is weighted and k and b come
// with a 1-sigma from its covariance (inflated when the points scatter more
// than their sigmas say). Linearity is the worst residual over full scale.

#include <optional>
#include <span>
#include <string>

#include "ratebench/core/result.h"

namespace ratebench::estimation {

// "rate:R" with R in deg/s (what a procedure's rate record is labelled);
// nullopt for anything else.
std::optional<double> parse_rate_label_degps(const std::string& label);

struct RatePoint {
  double commanded_radps = 0.0;
  double measured_radps = 0.0;
  double sigma_radps = 0.0;  // 1-sigma of the measured mean (<= 0: unknown)
};

struct RateScaleFit {
  double scale_factor = 0.0, sigma_scale_factor = 0.0;  // k (a ratio; ppm = 1e6 k)
  double bias_radps = 0.0, sigma_bias_radps = 0.0;
  double linearity = 0.0;  // max |residual| / (|1 + k| max |commanded|), a ratio
  size_t points = 0;
};

// Needs two distinct rates or more.
Result<RateScaleFit> fit_rate_scale(std::span<const RatePoint> points);

}  // namespace ratebench::estimation
