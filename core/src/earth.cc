#include "ratebench/core/earth.h"

#include <cmath>

namespace ratebench::earth {

namespace {
constexpr double kGammaEquator_mps2 = 9.7803253359;  // normal gravity at the equator
constexpr double kSomiglianaK = 0.00193185265241;    // (b gamma_p) / (a gamma_e) - 1
constexpr double kGravityRatioM = 0.00344978650684;  // omega^2 a^2 b / GM
}  // namespace

double normal_gravity_mps2(double lat_rad, double height_m) {
  const double s2 = std::sin(lat_rad) * std::sin(lat_rad);
  const double gamma0 = kGammaEquator_mps2 * (1.0 + kSomiglianaK * s2) / std::sqrt(1.0 - kEccentricitySq * s2);
  const double h_over_a = height_m / kSemiMajor_m;
  return gamma0 * (1.0 - 2.0 * (1.0 + kFlattening + kGravityRatioM - 2.0 * kFlattening * s2) * h_over_a +
                   3.0 * h_over_a * h_over_a);
}

Eigen::Vector3d earth_rate_n_radps(double lat_rad) {
  return {kRate_radps * std::cos(lat_rad), 0.0, -kRate_radps * std::sin(lat_rad)};
}

double meridian_radius_m(double lat_rad) {
  const double s2 = std::sin(lat_rad) * std::sin(lat_rad);
  return kSemiMajor_m * (1.0 - kEccentricitySq) / std::pow(1.0 - kEccentricitySq * s2, 1.5);
}

double prime_vertical_radius_m(double lat_rad) {
  const double s2 = std::sin(lat_rad) * std::sin(lat_rad);
  return kSemiMajor_m / std::sqrt(1.0 - kEccentricitySq * s2);
}

}  // namespace ratebench::earth
