#pragma once
// Earth model: WGS-84 ellipsoid, normal gravity and earth rate, in the NED
// navigation frame. Shared by estimation (what the sensors should read) and
// the simulated lab (what they do read), so both use the same numbers.

#include <Eigen/Core>

namespace ratebench::earth {

inline constexpr double kRate_radps = 7.292115e-5;                            // WGS-84 omega_ie
inline constexpr double kSemiMajor_m = 6378137.0;                             // a
inline constexpr double kFlattening = 1.0 / 298.257223563;                    // f
inline constexpr double kEccentricitySq = kFlattening * (2.0 - kFlattening);  // e^2

// Normal gravity magnitude (m/s^2) at geodetic latitude and ellipsoidal
// height: Somigliana's closed form on the ellipsoid, with the second-order
// free-air correction for height (NIMA TR8350.2, Eq. 4-1 and 4-3).
double normal_gravity_mps2(double lat_rad, double height_m);

// Earth rate in NED at latitude: [omega cos L, 0, -omega sin L].
Eigen::Vector3d earth_rate_n_radps(double lat_rad);

// Gravity in NED (down positive) of magnitude g_mps2.
inline Eigen::Vector3d gravity_n_mps2(double g_mps2) { return {0.0, 0.0, g_mps2}; }

// Meridian (north-south) and prime-vertical (east-west) radii of curvature.
double meridian_radius_m(double lat_rad);
double prime_vertical_radius_m(double lat_rad);

}  // namespace ratebench::earth
