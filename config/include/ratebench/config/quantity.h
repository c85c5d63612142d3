#pragma once
// Quantities as people write them in bench files and procedures: a number
// and a unit ("90 deg", "10 deg/s", "3 min", "300 ug"). Each dimension has
// one internal unit, the one the drivers and estimators take: deg, deg/s,
// deg/s^2, s, rad/s (gyro bias), m/s^2 (accelerometer bias), a plain ratio
// (scale factor). Conversion happens once, when the file is loaded.

#include <string>
#include <string_view>

#include "ratebench/core/result.h"

namespace ratebench::config {

enum class Dimension {
  kAngle,           // deg; also rad, arcsec, arcmin, mrad, urad
  kRate,            // deg/s; also deg/h, rad/s, rpm
  kAccel,           // deg/s^2
  kTime,            // s; also ms, min, h
  kGyroBias,        // rad/s; written deg/h, deg/s, rad/s
  kAccelBias,       // m/s^2; written ug, mg, g, m/s^2
  kRatio,           // 1; written ppm, %, or bare
  kTemperature,     // degC
  kRandomWalk,      // deg/sqrt(h): an angle random walk
  kCount,           // a bare number
  kRateRandomWalk,  // deg/h/sqrt(h): a rate random walk (a gyro bias's drift)
};

const char* dimension_name(Dimension d);

// Parses "VALUE UNIT" (or a bare number where the dimension allows one) into
// the dimension's internal unit. The error says what units are accepted.
Result<double> parse_quantity(std::string_view text, Dimension d);

}  // namespace ratebench::config
