#pragma once
// Simulated turn-ons of one IMU recorded into a store, for report tests,
// the make_trials tool and benchmarks. Each trial is a new power-up of a
// tactical-grade unit at rest at 47.92 deg (a new turn-on bias), an hour
// apart; with `align` the fine alignment of each trial is stored as
// `analyze align --save` stores it. With `rotation`, each trial is the
// turn-on procedure's: a record labelled "before", a 90 deg turn about the
// vertical outside any record, a record labelled "after", and the rotation
// method's estimates stored as the runner stores them (rotation.gyro_bias_x
// ... in deg/h with their 1-sigma, rotation.azimuth in deg).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/db/store.h"

namespace ratebench::testutil {

struct SimTrialsOptions {
  std::string serial = "SN-SIM";
  int trials = 10;
  double seconds = 120.0;
  double rate_hz = 20.0;
  bool align = false;
  bool rotation = false;
  bool turn_in_record = false;  // rotation: the turn is labelled "after" too (a record begun too early)
  double heading_deg = 40.0;    // of body x at the start
  uint64_t seed = 42;
  // Marked as recorded on the simulated lab, as `ratebench run` on it marks
  // them; unmarked, they stand for a real bench's trials in report tests.
  bool mark_simulated = false;
};

// Returns the true total gyro bias (rad/s) of every trial, in order.
Result<std::vector<Eigen::Vector3d>> add_simulated_trials(db::Store& store, const SimTrialsOptions& options);

}  // namespace ratebench::testutil
