#pragma once
// The bench's instruments behind small interfaces. The runner and the
// inspection commands see only these; which protocol, transport or simulator
// is behind them is chosen by the composition root (bench/) from the bench
// file. Every call that talks to a device returns a Result: a fault is a
// value naming the instrument and the register or field, never an exception.

#include <optional>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"

namespace ratebench::drivers {

struct Identity {
  std::string model;
  std::string serial;
  std::string firmware;  // empty where the device does not say
  // Where it came from: "device" (the instrument said it over its protocol)
  // or "bench file" (the instrument did not identify; the bench file names it).
  std::string source = "device";
};

// Motion limits of one table axis, from the bench file. Drivers refuse any
// command outside them; they never clip silently.
struct AxisLimits {
  double max_rate_degps = 0.0;
  double max_accel_degps2 = 0.0;
  double min_position_deg = -1e300;  // travel; unlimited for slip-ring axes
  double max_position_deg = 1e300;
};

class RateTable {
 public:
  virtual ~RateTable() = default;
  virtual Result<Identity> identify() = 0;
  virtual int axes() const = 0;
  virtual Result<TableAxisState> state(int axis) = 0;
  virtual Status home(int axis) = 0;
  virtual Status move_absolute(int axis, double position_deg, double rate_degps, double accel_degps2) = 0;
  virtual Status move_relative(int axis, double delta_deg, double rate_degps, double accel_degps2) = 0;
  virtual Status constant_rate(int axis, double rate_degps, double accel_degps2) = 0;
  // Brings the axis to a controlled stop. Must be safe to call at any time.
  virtual Status stop(int axis) = 0;
  // Keeps the controller's watchdog from stopping the table.
  virtual Status keep_alive() = 0;
  // Arms the controller's host-loss stop: when keep_alive() has not been
  // called for timeout_s of wall time, the controller stops every axis and
  // reports it (AxisFlags::watchdog_tripped). 0 disarms. Only the process
  // that commands motion arms it (MotionSupervisor); looking never does.
  virtual Status arm_watchdog(double timeout_s) = 0;
  // Where the controller is ("tcp 127.0.0.1:1502 unit 1"), for messages and
  // the bench lock.
  virtual std::string endpoint() const = 0;
};

class Level {
 public:
  virtual ~Level() = default;
  virtual Result<Identity> identify() = 0;
  virtual Result<LevelSample> read() = 0;
};

// Link health of an IMU stream: what a technician watches during a record.
struct ImuHealth {
  uint64_t frames = 0;
  uint64_t identity_frames = 0;  // the unit's identification, sent at power-on
  uint64_t checksum_errors = 0;
  uint64_t counter_gaps = 0;  // frames missing by the device's counter
  uint64_t resyncs = 0;
  uint64_t bytes_discarded = 0;
};

class Imu {
 public:
  virtual ~Imu() = default;
  // The unit as it identified itself when it last did, else as the bench
  // file names it (source "bench file").
  virtual Result<Identity> identify() = 0;
  // What the unit said of itself since the last restart() (its power-on
  // identification), if it said anything yet.
  virtual std::optional<Identity> identified_since_restart() const { return std::nullopt; }
  // Appends the samples that arrived since the last call (up to max).
  virtual Result<size_t> poll(std::vector<ImuSample>& out, size_t max) = 0;
  virtual ImuHealth health() const = 0;
  // Forgets the stream's timing, as after a power cycle: the next frame
  // starts a new time base, and silence before it is not a fault.
  virtual void restart() {}
};

class PowerSwitch {
 public:
  virtual ~PowerSwitch() = default;
  virtual Status set(bool on) = 0;
  virtual Result<bool> get() = 0;
};

}  // namespace ratebench::drivers
