#pragma once
// An IMU's noise figures as a technician reads them off a long static
// record's Allan deviation or Gauss-Markov fit (`analyze allan`, `analyze
// gm`) or off the data sheet, in the units written there. The bench file's
// `imu: gyro_noise:` / `accel_noise:` carry them for the unit on the bench
// (docs/bench-file.md); a rotation step's `gyro_noise:` overrides the gyro's
// for that step (docs/procedures.md). NaN: not given.

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include "ratebench/config/quantity.h"
#include "ratebench/core/result.h"

namespace YAML {
class Node;
}
namespace ratebench::config {
class Fields;
}

namespace ratebench::drivers {

struct GyroNoise {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  double arw_degpsqrth = kNone;           // N, angle random walk, deg/sqrt(h)
  double rrw_degphpsqrth = kNone;         // K, rate random walk, deg/h/sqrt(h)
  double bias_instability_degph = kNone;  // B, bias instability (flicker), deg/h
  double gm_sigma_degph = kNone;          // Gauss-Markov drift, stationary 1-sigma, deg/h (with gm_tau_s)
  double gm_tau_s = kNone;                // its time constant, s
  std::string where;                      // file:line:column of the block read ("": none), for the run's record
  bool given() const {
    return std::isfinite(arw_degpsqrth) || std::isfinite(rrw_degphpsqrth) || std::isfinite(bias_instability_degph) ||
           std::isfinite(gm_sigma_degph);
  }
};

// The accelerometers' in-run drift (the alignment filter's Gauss-Markov
// states). Their white noise (VRW) is not here: every record measures it
// better than a data sheet states it (fine alignment takes it from the data).
struct AccelNoise {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  double gm_sigma_ug = kNone;  // Gauss-Markov drift, stationary 1-sigma, micro-g (with gm_tau_s)
  double gm_tau_s = kNone;     // its time constant, s
  std::string where;           // file:line:column of the block read ("": none)
  bool given() const { return std::isfinite(gm_sigma_ug); }
};

// Reads one figure's node into its dimension's internal unit
// (config/quantity.h): the bench file as written, a procedure after
// substituting its $parameters. Errors say file:line:column.
using ReadQuantity = std::function<Result<double>(const YAML::Node&, config::Dimension)>;

// The one reader of a `gyro_noise:` block (the bench file's imu, a rotation
// step): {arw, rrw, bias_instability, gm_sigma, gm_tau}, at least one,
// gm_sigma with gm_tau. Each figure positive, finite and under an absurd
// bound, so that a figure in the wrong unit is caught where it is written;
// every error names the field.
Result<GyroNoise> read_gyro_noise(const config::Fields& block, const ReadQuantity& read);
// An `accel_noise:` block: {gm_sigma, gm_tau}, both.
Result<AccelNoise> read_accel_noise(const config::Fields& block, const ReadQuantity& read);

}  // namespace ratebench::drivers
