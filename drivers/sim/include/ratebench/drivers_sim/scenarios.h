#pragma once
// Ready-made scenarios of the truth model: the motions that calibration
// tests and the simulated lab script again and again. Static segments are
// labelled as the canonical CSV's pos column wants them (the body axis that
// points up), turns as rot:AXIS:DEG.

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "ratebench/drivers_sim/truth.h"

namespace ratebench::sim {

// "+x" ... "-z": the body axis nearest to up for attitude C_n_b.
std::string up_label(const Eigen::Matrix3d& C_n_b);

// A 20 s rest, then `positions - 1` turns about random body axes, each
// followed by a hold of hold_s. axis_faces: every turn is +-90 deg, so the
// holds are axis-up faces (known-orientation tests); otherwise 40 to 140 deg
// (orientation-free tests).
Scenario tumble(int positions, double hold_s, double turn_s, uint64_t seed, bool axis_faces,
                const Eigen::Matrix3d& C_n_b0 = Eigen::Matrix3d::Identity());

}  // namespace ratebench::sim
