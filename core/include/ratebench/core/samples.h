#pragma once
// Sample types every module exchanges. Frames and units are in the names:
//   _b   IMU body frame, axes as labelled on the unit
//   _n   navigation frame, NED (north, east, down)
//   _s, _radps, _mps2, _deg, _c  seconds, rad/s, m/s^2, degrees, Celsius.
// Drivers produce these; estimation consumes them; the store keeps them.

#include <Eigen/Core>
#include <cstdint>

namespace ratebench {

struct ImuSample {
  double t_s = 0.0;                                         // sensor time
  Eigen::Vector3d omega_b_radps = Eigen::Vector3d::Zero();  // angular rate, body
  Eigen::Vector3d f_b_mps2 = Eigen::Vector3d::Zero();       // specific force, body
  double temp_c = 0.0;                                      // sensor temperature
  uint32_t status = 0;                                      // device status word, 0 = healthy
  uint32_t counter = 0;                                     // device frame counter
};

struct LevelSample {
  double t_s = 0.0;
  double tilt_x_deg = 0.0;  // rotation about the level's x axis
  double tilt_y_deg = 0.0;  // rotation about the level's y axis
  double temp_c = 0.0;
  bool has_temp = false;  // not every level reports temperature
};

// State flags of one table axis, as every table driver reports them.
struct AxisFlags {
  bool in_position = false;
  bool at_rate = false;
  bool moving = false;
  bool homed = false;
  bool fault = false;
  bool interlock_open = false;
  bool estop = false;
  bool watchdog_tripped = false;  // the controller stopped because the host went quiet
};

enum class AxisMode : uint8_t { kIdle = 0, kPosition = 1, kRate = 2, kHoming = 3 };

struct TableAxisState {
  double t_s = 0.0;
  double position_deg = 0.0;  // table angle, right-handed about the axis
  double rate_degps = 0.0;
  AxisMode mode = AxisMode::kIdle;
  AxisFlags flags;
};

}  // namespace ratebench
