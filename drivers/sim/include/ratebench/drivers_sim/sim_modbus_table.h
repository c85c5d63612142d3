#pragma once
// A simulated rate table that serves ratebench's Modbus register map
// (drivers/modbus_table.h) over Modbus TCP on loopback, through libmodbus's
// own server code, so the real driver is what tests exercise. Kinematics run
// on the bench clock (so the table moves K times faster under a ScaledClock):
// rate ramps at the commanded acceleration, position moves follow a
// trapezoidal profile, homing goes to 0 deg, and an expired watchdog stops
// every axis. Faults can be injected: Modbus exception replies, no reply at
// all (a timeout), an open interlock and a table fault.

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "ratebench/core/clock.h"
#include "ratebench/drivers/modbus_table.h"

namespace ratebench::sim {

struct SimTableOptions {
  int axes = 1;
  drivers::WordOrder word_order = drivers::WordOrder::kHighWordFirst;
  int unit_id = 1;
  std::string model = "RB-SIM-1291", serial = "SIM0001", firmware = "1.0";
};

class SimModbusTable {
 public:
  SimModbusTable(Clock& clock, const SimTableOptions& options);
  ~SimModbusTable();
  // Binds 127.0.0.1 on an ephemeral port and serves until stop().
  Status start();
  void stop();
  int port() const { return port_; }

  // Fault injection.
  void reply_exception_next(int code) { exception_next_ = code; }
  void drop_replies(int n) { drop_replies_ = n; }
  void set_interlock_open(bool open);
  void set_fault(uint16_t code);

  // Truth, for tests.
  double position_deg(int axis);
  double rate_degps(int axis);

 private:
  struct Axis {
    uint16_t mode = 0;
    double pos = 0.0, rate = 0.0, target = 0.0, vmax = 0.0, accel = 1.0, rate_cmd = 0.0;
    bool homed = false, stopping = false;
    uint16_t fault = 0;
  };
  void serve();
  void advance_to(int64_t t_ns);
  void step(Axis& a, double dt);
  void publish();
  void execute_commands();

  Clock& clock_;
  SimTableOptions o_;
  std::vector<Axis> axes_;
  std::mutex mu_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<int> exception_next_{0}, drop_replies_{0};
  bool interlock_open_ = false;
  int port_ = 0;
  int listen_fd_ = -1;
  void* ctx_ = nullptr;      // modbus_t*
  void* mapping_ = nullptr;  // modbus_mapping_t*
  int64_t last_ns_ = 0;
  uint16_t last_watchdog_ = 0;
  int64_t watchdog_seen_ns_ = 0;
};

}  // namespace ratebench::sim
