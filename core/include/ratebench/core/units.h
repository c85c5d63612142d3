#pragma once
// Unit conversions, written once. Internally everything is SI (rad, rad/s,
// m/s^2, s); people read deg, deg/h, micro-g, ppm and arcsec, so conversions
// happen at the edges (reports, command output, procedure files).

#include <numbers>

namespace ratebench::units {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kDegPerRad = 180.0 / kPi;
inline constexpr double kRadPerDeg = kPi / 180.0;
inline constexpr double kSecondsPerHour = 3600.0;
// Standard gravity, the definition of the "g" in micro-g (not local gravity).
inline constexpr double kStandardGravity_mps2 = 9.80665;

constexpr double deg_to_rad(double deg) { return deg * kRadPerDeg; }
constexpr double rad_to_deg(double rad) { return rad * kDegPerRad; }
constexpr double radps_to_degph(double radps) { return radps * kDegPerRad * kSecondsPerHour; }
constexpr double degph_to_radps(double degph) { return degph * kRadPerDeg / kSecondsPerHour; }
constexpr double mps2_to_ug(double mps2) { return mps2 / kStandardGravity_mps2 * 1e6; }
constexpr double ug_to_mps2(double ug) { return ug * 1e-6 * kStandardGravity_mps2; }
constexpr double rad_to_arcsec(double rad) { return rad * kDegPerRad * 3600.0; }
constexpr double ratio_to_ppm(double ratio) { return ratio * 1e6; }
// Angle random walk: rad/sqrt(s) -> deg/sqrt(h).
constexpr double radpsqrts_to_degpsqrth(double v) { return v * kDegPerRad * 60.0; }
// Velocity random walk: m/s/sqrt(s) -> m/s/sqrt(h).
constexpr double mpspsqrts_to_mpspsqrth(double v) { return v * 60.0; }

}  // namespace ratebench::units
