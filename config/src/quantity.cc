#include "ratebench/config/quantity.h"

#include <fast_float/fast_float.h>

#include <cmath>
#include <string>
#include <vector>

#include "ratebench/core/units.h"

namespace ratebench::config {

namespace {

struct UnitFactor {
  const char* name;
  double factor;  // to the internal unit
};

const std::vector<UnitFactor>& units_of(Dimension d) {
  using namespace units;
  static const std::vector<UnitFactor> angle{
      {"deg", 1.0},           {"rad", kDegPerRad},     {"mrad", 1e-3 * kDegPerRad}, {"urad", 1e-6 * kDegPerRad},
      {"arcmin", 1.0 / 60.0}, {"arcsec", 1.0 / 3600.0}};
  static const std::vector<UnitFactor> rate{
      {"deg/s", 1.0}, {"deg/h", 1.0 / 3600.0}, {"rad/s", kDegPerRad}, {"rpm", 6.0}};
  static const std::vector<UnitFactor> accel{{"deg/s^2", 1.0}, {"deg/s2", 1.0}, {"rad/s^2", kDegPerRad}};
  static const std::vector<UnitFactor> time{{"s", 1.0}, {"ms", 1e-3}, {"min", 60.0}, {"h", 3600.0}};
  static const std::vector<UnitFactor> gyro_bias{{"deg/h", degph_to_radps(1.0)}, {"deg/s", kRadPerDeg}, {"rad/s", 1.0}};
  static const std::vector<UnitFactor> accel_bias{
      {"ug", ug_to_mps2(1.0)}, {"mg", ug_to_mps2(1e3)}, {"g", kStandardGravity_mps2}, {"m/s^2", 1.0}};
  static const std::vector<UnitFactor> ratio{{"ppm", 1e-6}, {"%", 1e-2}, {"", 1.0}};
  static const std::vector<UnitFactor> temperature{{"degC", 1.0}, {"C", 1.0}};
  static const std::vector<UnitFactor> random_walk{{"deg/sqrt(h)", 1.0}};
  static const std::vector<UnitFactor> rate_random_walk{{"deg/h/sqrt(h)", 1.0}};
  static const std::vector<UnitFactor> count{{"", 1.0}};
  switch (d) {
    case Dimension::kAngle:
      return angle;
    case Dimension::kRate:
      return rate;
    case Dimension::kAccel:
      return accel;
    case Dimension::kTime:
      return time;
    case Dimension::kGyroBias:
      return gyro_bias;
    case Dimension::kAccelBias:
      return accel_bias;
    case Dimension::kRatio:
      return ratio;
    case Dimension::kTemperature:
      return temperature;
    case Dimension::kRandomWalk:
      return random_walk;
    case Dimension::kRateRandomWalk:
      return rate_random_walk;
    case Dimension::kCount:
      return count;
  }
  return count;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

}  // namespace

const char* dimension_name(Dimension d) {
  switch (d) {
    case Dimension::kAngle:
      return "an angle";
    case Dimension::kRate:
      return "a rate";
    case Dimension::kAccel:
      return "an angular acceleration";
    case Dimension::kTime:
      return "a time";
    case Dimension::kGyroBias:
      return "a gyro bias";
    case Dimension::kAccelBias:
      return "an accelerometer bias";
    case Dimension::kRatio:
      return "a ratio";
    case Dimension::kTemperature:
      return "a temperature";
    case Dimension::kRandomWalk:
      return "an angle random walk";
    case Dimension::kRateRandomWalk:
      return "a rate random walk";
    case Dimension::kCount:
      return "a number";
  }
  return "a quantity";
}

Result<double> parse_quantity(std::string_view text, Dimension d) {
  const std::string_view s = trim(text);
  double v = 0.0;
  const auto r = fast_float::from_chars(s.data(), s.data() + s.size(), v);
  const auto accepted = [d] {
    std::string list;
    for (const UnitFactor& u : units_of(d)) {
      if (!*u.name) continue;
      list += list.empty() ? "" : ", ";
      list += u.name;
    }
    return list.empty() ? std::string("a bare number") : list;
  };
  if (r.ec != std::errc() || !std::isfinite(v)) {
    return Error::bad_input("\"" + std::string(s) + "\" is not " + dimension_name(d) +
                            " (write a number and one of: " + accepted() + ")");
  }
  const std::string_view unit = trim(std::string_view(r.ptr, static_cast<size_t>(s.data() + s.size() - r.ptr)));
  for (const UnitFactor& u : units_of(d)) {
    if (unit == u.name) return v * u.factor;
  }
  if (unit.empty()) {
    return Error::bad_input("\"" + std::string(s) + "\" has no unit: " + dimension_name(d) +
                            " needs one of: " + accepted());
  }
  return Error::bad_input("unit \"" + std::string(unit) + "\" is not a unit of " + dimension_name(d) +
                          " (accepted: " + accepted() + ")");
}

}  // namespace ratebench::config
