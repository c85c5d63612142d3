#include "ratebench/drivers_sim/sim_modbus_table.h"

#include <modbus/modbus.h>

#include <cmath>

namespace ratebench::sim {

using namespace drivers::modbus_map;

SimModbusTable::SimModbusTable(TableKinematics& table, const SimTableOptions& o)
    : table_(table),
      o_(o),
      server_(
          o.link, o.unit_id, 0, kRegisters, [this](modbus_mapping_t& m) { publish(m.tab_registers); },
          [this](modbus_mapping_t& m) {
            execute_commands(m.tab_registers);
            publish(m.tab_registers);
          }) {}

Status SimModbusTable::start() {
  if (Status s = server_.start(); !s) return s;
  return Status::success();
}

void SimModbusTable::publish(uint16_t* r) {
  r[kAxes] = static_cast<uint16_t>(table_.axes());
  const auto put_text = [r](int at, int n, const std::string& s) {
    for (int i = 0; i < n; ++i) {
      const char a = 2 * i < static_cast<int>(s.size()) ? s[static_cast<size_t>(2 * i)] : 0;
      const char b = 2 * i + 1 < static_cast<int>(s.size()) ? s[static_cast<size_t>(2 * i + 1)] : 0;
      r[at + i] = static_cast<uint16_t>((static_cast<uint8_t>(a) << 8) | static_cast<uint8_t>(b));
    }
  };
  put_text(kModel, 16, o_.model);
  put_text(kSerial, 8, o_.serial);
  put_text(kFirmware, 4, o_.firmware);
  for (int k = 0; k < table_.axes(); ++k) {
    const TableAxisState s = table_.state(k);
    uint16_t* base = r + k * kAxisStride;
    drivers::put_float(base + kPosition, static_cast<float>(s.position_deg), o_.word_order);
    drivers::put_float(base + kRate, static_cast<float>(s.rate_degps), o_.word_order);
    base[kMode] = static_cast<uint16_t>(s.mode);
    uint16_t b = 0;
    if (s.flags.in_position) b |= kInPosition;
    if (s.flags.at_rate) b |= kAtRate;
    if (s.flags.moving) b |= kMoving;
    if (s.flags.homed) b |= kHomed;
    if (s.flags.fault) b |= kFaultBit;
    if (s.flags.interlock_open) b |= kInterlockOpen;
    if (s.flags.estop) b |= kEstop;
    if (s.flags.watchdog_tripped) b |= kWatchdogTripped;
    base[kStatus] = b;
    base[kFault] = table_.fault_code(k);
  }
}

void SimModbusTable::execute_commands(uint16_t* r) {
  if (r[kWatchdog] != last_watchdog_) last_watchdog_ = r[kWatchdog], table_.feed_watchdog();
  if (r[kWatchdogTimeout] != last_timeout_)
    last_timeout_ = r[kWatchdogTimeout], table_.set_watchdog_timeout_ms(last_timeout_);
  for (int k = 0; k < table_.axes(); ++k) {
    uint16_t* base = r + k * kAxisStride;
    const uint16_t cmd = base[kCommand];
    if (!cmd) continue;
    base[kCommand] = 0;
    const double tp = drivers::get_float(base + kTargetPosition, o_.word_order);
    const double tr = drivers::get_float(base + kTargetRate, o_.word_order);
    const double ac = drivers::get_float(base + kAccel, o_.word_order);
    switch (cmd) {  // a refused command (interlock, fault) shows in the status bits
      case kMoveAbsolute:
        table_.move_absolute(k, tp, tr, ac);
        break;
      case kMoveRelative:
        table_.move_relative(k, tp, tr, ac);
        break;
      case kConstantRate:
        table_.constant_rate(k, tr, ac);
        break;
      case kHome:
        table_.home(k);
        break;
      case kStop:
        table_.stop(k);
        break;
      case kResetFault:
        table_.reset_fault(k);
        break;
      default:
        break;
    }
  }
}

}  // namespace ratebench::sim
