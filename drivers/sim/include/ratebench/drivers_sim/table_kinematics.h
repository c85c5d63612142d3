#pragma once
// The simulated rate table's physics, shared by every protocol front end
// (Modbus, ASCII), so that one table answers the same whichever way it is
// asked. Time comes from the bench clock; every call first brings the model
// up to the clock's now, in 1 ms steps: the rate ramps at the commanded
// acceleration; position moves and homing follow a trapezoid; a stop
// decelerates to rest; an open interlock or a fault stops the table and
// blocks motion commands; a watchdog that is not fed stops every axis and
// says so (watchdog_tripped, cleared by the next motion command).
// Thread-safe.

#include <cstdint>
#include <mutex>
#include <vector>

#include "ratebench/core/clock.h"
#include "ratebench/core/samples.h"

namespace ratebench::sim {

class TableKinematics {
 public:
  TableKinematics(Clock& clock, int axes);
  int axes() const { return static_cast<int>(axes_.size()); }

  // Motion commands; false when the controller refuses (interlock, fault).
  bool move_absolute(int axis, double position_deg, double rate_degps, double accel_degps2);
  bool move_relative(int axis, double delta_deg, double rate_degps, double accel_degps2);
  bool constant_rate(int axis, double rate_degps, double accel_degps2);
  bool home(int axis);
  void stop(int axis);
  void reset_fault(int axis);

  void feed_watchdog();
  void set_watchdog_timeout_ms(int ms);
  // The watchdog guards against a host that hangs, which takes wall time:
  // at `speed` times the wall clock its timeout is that many times longer in
  // bench time (1 for a real-time table).
  void set_watchdog_speed(double speed) { watchdog_speed_ = speed; }
  void set_interlock_open(bool open);
  void set_estop(bool pressed);
  void trip_watchdog();  // as if the host had gone quiet (fault injection)
  void set_fault(uint16_t code);

  TableAxisState state(int axis);
  // Every axis's position at one instant (the model brought up to now);
  // returns that instant, bench seconds.
  double positions_deg(std::vector<double>& out);
  // Every axis's position at each of `times_s` (bench seconds, at most now;
  // the model is brought up to now first), axis-major per time: out[i * axes
  // + k]. Exact to the model's 1 ms step over the last kHistorySteps steps of
  // motion, however late the caller asks: the simulated IMU, starved of CPU,
  // still sees the table where it was at each sample's time.
  void positions_at(const std::vector<double>& times_s, std::vector<double>& out);
  static constexpr size_t kHistorySteps = 1u << 18;
  uint16_t fault_code(int axis);
  bool interlock_open();

 private:
  struct Axis {
    AxisMode mode = AxisMode::kIdle;
    double pos = 0.0, rate = 0.0, target = 0.0, vmax = 0.0, accel = 1.0, rate_cmd = 0.0;
    bool homed = false, stopping = false;
    uint16_t fault = 0;
  };
  void advance();  // with mu_ held
  // Positions at t into the history (the axes' own when `pos` is empty); with mu_ held.
  void remember(int64_t t_ns, const std::vector<double>& pos = {});
  void step(Axis& a, double dt);
  bool blocked(const Axis& a) const { return interlock_open_ || estop_ || a.fault != 0; }

  Clock& clock_;
  std::mutex mu_;
  std::vector<Axis> axes_;
  int64_t last_ns_;
  int64_t watchdog_fed_ns_;
  int watchdog_timeout_ms_ = 0;
  double watchdog_speed_ = 1.0;
  bool interlock_open_ = false;
  bool estop_ = false;
  bool watchdog_tripped_ = false;
  // Positions over time: an entry where motion starts or goes on, none
  // while every axis holds still (interpolation across a hold keeps it).
  std::vector<int64_t> hist_t_;
  std::vector<double> hist_pos_;  // kHistorySteps x axes, a ring
  size_t hist_head_ = 0, hist_size_ = 0;
  bool held_ = true;            // the last step changed no position
  std::vector<double> before_;  // positions before the step under way
};

}  // namespace ratebench::sim
