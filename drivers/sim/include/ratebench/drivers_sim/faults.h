#pragma once
// Fault injection for the simulated lab, from `ratebench sim --faults SPEC`.
// SPEC is a comma-separated list of NAME[=VALUE][@START[+DURATION]], times
// in bench (simulated) time with units, e.g.
//   imu.crc=0.001,imu.garbage=0.01@60s,interlock@5min+30s,table.fault=12@400s
// A fault with no START is active from the start; with no DURATION, until
// the end. docs/simulated-lab.md lists every NAME; VALUE is a probability per
// frame or line for the rate faults, a code for exceptions and table faults,
// a count of lost replies for modbus.timeout.

#include <string>
#include <vector>

#include "ratebench/core/result.h"

namespace ratebench::sim {

enum class FaultKind {
  kModbusTimeout,    // lost replies (the client times out); VALUE = how many, default all in the window
  kModbusException,  // the next reply is an exception; VALUE = code (default 4)
  kModbusDrop,       // every Modbus connection is dropped
  kTableDisconnect,  // the table answers nothing on any protocol
  kTableFault,       // the controller latches a fault; VALUE = code (default 12)
  kInterlock,        // the interlock opens (closes again after DURATION)
  kEstop,            // the emergency stop is pressed (released after DURATION)
  kWatchdogTrip,     // the controller's host-loss watchdog trips, as if the host went quiet
  kTableGarbage,     // the ASCII table answers non-UTF-8 garbage (its commands still act)
  kImuDisconnect,    // the IMU link goes silent (TCP: the connection drops)
  kImuGarbage,       // random bytes between frames; VALUE = probability per frame
  kImuCrc,           // a corrupted byte; VALUE = probability per frame
  kImuDrop,          // frames never sent; VALUE = probability per frame
  kLevelDisconnect,  // the level goes silent
  kLevelGarbage,     // a malformed line; VALUE = probability per line
  kPowerDisconnect,  // the relay's I/O module answers nothing
};

struct Fault {
  FaultKind kind;
  double value = 0.0;
  double start_s = 0.0;
  double duration_s = -1.0;  // < 0: until the end
  bool active_at(double t_s) const { return t_s >= start_s && (duration_s < 0.0 || t_s < start_s + duration_s); }
};

// Errors name the item and say what is accepted (exit status 2).
Result<std::vector<Fault>> parse_faults(const std::string& spec);

}  // namespace ratebench::sim
