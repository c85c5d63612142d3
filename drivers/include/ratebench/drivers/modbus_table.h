#pragma once
// ratebench's Modbus register map for a rate table, and the driver that
// speaks it over Modbus TCP or RTU (libmodbus, through ModbusLink). docs/modbus-register-map.md is the
// reference for integrators; the constants below are its single source.
//
// Holding registers (function codes 3 and 16), 0-based addresses. A 32-bit
// float spans two registers; the word order is configurable because real
// devices disagree (kHighWordFirst = ABCD, kLowWordFirst = CDAB).
//   per axis k (k = 0..2), at base 32 k:
//     +0  position, deg (float, read)      +2  rate, deg/s (float, read)
//     +4  mode (0 idle, 1 position, 2 rate, 3 homing)
//     +5  status bits: 0 in-position, 1 at-rate, 2 moving, 3 homed,
//         4 fault, 5 interlock open, 6 e-stop, 7 watchdog tripped
//     +6  fault code (0 = none)
//     +10 target position, deg (float)     +12 rate for moves / constant rate, deg/s (float)
//     +14 acceleration, deg/s^2 (float)
//     +16 command (write): 1 move absolute, 2 move relative, 3 constant rate,
//         4 home, 5 stop, 6 reset fault
//   +100 axes (1..3)       +101 watchdog counter (write any new value)
//   +102 watchdog timeout, ms (0 = off; the table stops when the counter
//        has not changed for that long)
//   +110.. model (16 registers, ASCII, 2 chars each, high byte first)
//   +126.. serial (8 registers)   +134.. firmware (4 registers)

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ratebench/core/clock.h"
#include "ratebench/drivers/instruments.h"
#include "ratebench/drivers/modbus_link.h"

namespace ratebench::drivers {

namespace modbus_map {
inline constexpr int kAxisStride = 32;
inline constexpr int kPosition = 0, kRate = 2, kMode = 4, kStatus = 5, kFault = 6;
inline constexpr int kTargetPosition = 10, kTargetRate = 12, kAccel = 14, kCommand = 16;
inline constexpr int kAxes = 100, kWatchdog = 101, kWatchdogTimeout = 102;
inline constexpr int kModel = 110, kSerial = 126, kFirmware = 134;
inline constexpr int kRegisters = 140;
enum Command : uint16_t {
  kMoveAbsolute = 1,
  kMoveRelative = 2,
  kConstantRate = 3,
  kHome = 4,
  kStop = 5,
  kResetFault = 6
};
enum StatusBit : uint16_t {
  kInPosition = 1 << 0,
  kAtRate = 1 << 1,
  kMoving = 1 << 2,
  kHomed = 1 << 3,
  kFaultBit = 1 << 4,
  kInterlockOpen = 1 << 5,
  kEstop = 1 << 6,
  kWatchdogTripped = 1 << 7
};
const char* register_name(int address);  // "axis 1 status", for messages
}  // namespace modbus_map

enum class WordOrder { kHighWordFirst, kLowWordFirst };

void put_float(uint16_t* regs, float v, WordOrder order);
float get_float(const uint16_t* regs, WordOrder order);

struct ModbusTableConfig : ModbusLinkConfig {
  WordOrder word_order = WordOrder::kHighWordFirst;
};

class ModbusRateTable final : public RateTable {
 public:
  // Connects; a refused or timed-out connection is a fault naming the endpoint.
  static Result<std::unique_ptr<ModbusRateTable>> connect(const ModbusTableConfig& config);

  Result<Identity> identify() override;
  int axes() const override { return axes_; }
  Result<TableAxisState> state(int axis) override;
  Status home(int axis) override;
  Status move_absolute(int axis, double position_deg, double rate_degps, double accel_degps2) override;
  Status move_relative(int axis, double delta_deg, double rate_degps, double accel_degps2) override;
  Status constant_rate(int axis, double rate_degps, double accel_degps2) override;
  Status stop(int axis) override;
  Status keep_alive() override;
  Status arm_watchdog(double timeout_s) override;
  std::string endpoint() const override { return link_->name(); }

 private:
  explicit ModbusRateTable(const ModbusTableConfig& c) : c_(c) {}
  Status read(int address, int count, uint16_t* out);
  Status write(int address, int count, const uint16_t* in);
  Status check_axis(int axis) const;
  Status check_float(int axis, const char* what, double v) const;
  Status command(int axis, uint16_t cmd);

  ModbusTableConfig c_;
  std::unique_ptr<ModbusLink> link_;
  int axes_ = 0;
  uint16_t watchdog_ = 0;
};

}  // namespace ratebench::drivers
