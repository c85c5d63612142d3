#pragma once
// Simulated turn-ons of one IMU recorded into a store, for report tests,
// the make_trials tool and benchmarks. Each trial is a new power-up of a
// tactical-grade unit at rest at 47.92 deg (a new turn-on bias), an hour
// apart; with `align` the fine alignment of each trial is stored as
// `analyze align --save` stores it.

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
  uint64_t seed = 42;
  // Marked as recorded on the simulated lab, as `ratebench run` on it marks
  // them; unmarked, they stand for a real bench's trials in report tests.
  bool mark_simulated = false;
};

// Returns the true total gyro bias (rad/s) of every trial, in order.
Result<std::vector<Eigen::Vector3d>> add_simulated_trials(db::Store& store, const SimTrialsOptions& options);

}  // namespace ratebench::testutil
