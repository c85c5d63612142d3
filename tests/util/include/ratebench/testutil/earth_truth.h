#pragma once
// The earth as the tests' simulators see it, written out from its published
// constants rather than taken from core/earth.h, so that a test of an
// estimator does not share its earth model.

#include <Eigen/Core>
#include <cmath>

namespace ratebench::testutil {

// The earth's rotation rate (IERS / WGS-84), rad/s.
constexpr double kEarthRate_radps = 7.2921150e-5;

// Normal gravity on the WGS-84 ellipsoid at geodetic latitude lat (Somigliana), m/s^2.
inline double normal_gravity_mps2(double lat_rad) {
  const double s2 = std::sin(lat_rad) * std::sin(lat_rad);
  return 9.7803253359 * (1.0 + 0.00193185265241 * s2) / std::sqrt(1.0 - 0.00669437999013 * s2);
}

// The earth rate in the local NED frame at latitude lat, rad/s.
inline Eigen::Vector3d earth_rate_ned_radps(double lat_rad) {
  return {kEarthRate_radps * std::cos(lat_rad), 0.0, -kEarthRate_radps * std::sin(lat_rad)};
}

}  // namespace ratebench::testutil
