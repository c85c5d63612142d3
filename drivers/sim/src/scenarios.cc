#include "ratebench/drivers_sim/scenarios.h"

#include <Eigen/Geometry>
#include <numbers>
#include <random>

namespace ratebench::sim {

std::string up_label(const Eigen::Matrix3d& C_n_b) {
  const Eigen::Vector3d up_b = C_n_b.transpose() * Eigen::Vector3d(0, 0, -1);
  Eigen::Index k = 0;
  up_b.cwiseAbs().maxCoeff(&k);
  return std::string(up_b[k] > 0 ? "+" : "-") + "xyz"[k];
}

Scenario tumble(int positions, double hold_s, double turn_s, uint64_t seed, bool axis_faces,
                const Eigen::Matrix3d& C_n_b0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(40.0, 140.0);
  std::vector<Segment> segs;
  Eigen::Matrix3d C = C_n_b0;
  segs.push_back(Segment::hold(20.0, up_label(C)));
  for (int i = 1; i < positions; ++i) {
    const int a = static_cast<int>(rng() % 3);
    double deg = axis_faces ? 90.0 : angle(rng);
    if (rng() % 2) deg = -deg;
    const Eigen::Vector3d axis = Eigen::Vector3d::Unit(a);
    segs.push_back(Segment::turn(turn_s, axis, deg * std::numbers::pi / 180.0,
                                 std::string("rot:") + "xyz"[a] + ":" + std::to_string(static_cast<int>(deg))));
    C = C * Eigen::AngleAxisd(deg * std::numbers::pi / 180.0, axis).toRotationMatrix();
    segs.push_back(Segment::hold(hold_s, up_label(C)));
  }
  return Scenario(C_n_b0, segs);
}

}  // namespace ratebench::sim
