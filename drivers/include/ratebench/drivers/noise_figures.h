#pragma once
// An IMU's noise figures as a technician reads them off a long static
// record's Allan deviation or Gauss-Markov fit (`analyze allan`, `analyze
// gm`) or off the data sheet, in the units written there. The bench file's
// `imu: gyro_noise:` / `accel_noise:` carry them for the unit on the bench
// (docs/bench-file.md); a rotation step's `gyro_noise:` overrides the gyro's
// for that step (docs/procedures.md). NaN: not given.

#include <cmath>
#include <limits>

namespace ratebench::drivers {

struct GyroNoise {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  double arw_degpsqrth = kNone;           // N, angle random walk, deg/sqrt(h)
  double rrw_degphpsqrth = kNone;         // K, rate random walk, deg/h/sqrt(h)
  double bias_instability_degph = kNone;  // B, bias instability (flicker), deg/h
  double gm_sigma_degph = kNone;          // Gauss-Markov drift, stationary 1-sigma, deg/h (with gm_tau_s)
  double gm_tau_s = kNone;                // its time constant, s
  bool given() const {
    return std::isfinite(arw_degpsqrth) || std::isfinite(rrw_degphpsqrth) || std::isfinite(bias_instability_degph) ||
           std::isfinite(gm_sigma_degph);
  }
};

// The accelerometers' in-run drift (the alignment filter's Gauss-Markov
// states). Their white noise is not here: every record measures it better
// than a data sheet states it (fine alignment takes it from the data).
struct AccelNoise {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  double gm_sigma_ug = kNone;  // Gauss-Markov drift, stationary 1-sigma, micro-g (with gm_tau_s)
  double gm_tau_s = kNone;     // its time constant, s
  bool given() const { return std::isfinite(gm_sigma_ug); }
};

}  // namespace ratebench::drivers
