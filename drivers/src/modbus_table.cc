#include "ratebench/drivers/modbus_table.h"

#include "ratebench/drivers/limits.h"

#include <bit>
#include <cmath>
#include <cstdio>

namespace ratebench::drivers {

namespace modbus_map {
const char* register_name(int address) {
  static thread_local char buf[64];
  if (address >= kAxes) {
    const char* n = address == kAxes              ? "axes"
                    : address == kWatchdog        ? "watchdog"
                    : address == kWatchdogTimeout ? "watchdog timeout"
                    : address < kSerial           ? "model"
                    : address < kFirmware         ? "serial"
                                                  : "firmware";
    std::snprintf(buf, sizeof buf, "%s (register %d)", n, address);
    return buf;
  }
  const int axis = address / kAxisStride, off = address % kAxisStride;
  const char* n = off < 2          ? "position"
                  : off < 4        ? "rate"
                  : off == kMode   ? "mode"
                  : off == kStatus ? "status"
                  : off == kFault  ? "fault code"
                  : off < 12       ? "target position"
                  : off < 14       ? "target rate"
                  : off < 16       ? "acceleration"
                                   : "command";
  std::snprintf(buf, sizeof buf, "axis %d %s (register %d)", axis + 1, n, address);
  return buf;
}
}  // namespace modbus_map

using namespace modbus_map;

void put_float(uint16_t* regs, float v, WordOrder order) {
  const uint32_t u = std::bit_cast<uint32_t>(v);
  const auto hi = static_cast<uint16_t>(u >> 16), lo = static_cast<uint16_t>(u);
  regs[0] = order == WordOrder::kHighWordFirst ? hi : lo;
  regs[1] = order == WordOrder::kHighWordFirst ? lo : hi;
}

float get_float(const uint16_t* regs, WordOrder order) {
  const uint32_t hi = order == WordOrder::kHighWordFirst ? regs[0] : regs[1];
  const uint32_t lo = order == WordOrder::kHighWordFirst ? regs[1] : regs[0];
  return std::bit_cast<float>((hi << 16) | lo);
}

Result<std::unique_ptr<ModbusRateTable>> ModbusRateTable::connect(const ModbusTableConfig& c) {
  std::unique_ptr<ModbusRateTable> t(new ModbusRateTable(c));
  Result<std::unique_ptr<ModbusLink>> link = ModbusLink::open(c);
  if (!link) return link.error();
  t->link_ = std::move(*link);
  uint16_t axes = 0;
  if (Status s = t->read(kAxes, 1, &axes); !s) return s.error();
  if (axes < 1 || axes > 3) {
    return Error::fault(t->link_->name() + ": the table reports " + std::to_string(axes) + " axes (register 100)");
  }
  t->axes_ = axes;
  // Continue the counter where the last client left it, so the first feed
  // is a change the controller sees. Connecting does not touch the watchdog's
  // timeout: only the process that commands motion arms it.
  if (Status s = t->read(kWatchdog, 1, &t->watchdog_); !s) return s.error();
  return t;
}

Status ModbusRateTable::read(int address, int count, uint16_t* out) {
  return link_->read_registers(address, count, out, register_name(address));
}

Status ModbusRateTable::write(int address, int count, const uint16_t* in) {
  return link_->write_registers(address, count, in, register_name(address));
}

Status ModbusRateTable::check_axis(int axis) const {
  if (axis < 0 || axis >= axes_) {
    return Error::bad_input("axis " + std::to_string(axis + 1) + " does not exist: the table has " +
                            std::to_string(axes_));
  }
  return Status::success();
}

// Parameters must fit a 32-bit float on the wire.
Status ModbusRateTable::check_float(int axis, const char* what, double v) const {
  return check_wire_value(axis, what, v, 1e7);
}

Status ModbusRateTable::command(int axis, uint16_t cmd) { return write(axis * kAxisStride + kCommand, 1, &cmd); }

Result<Identity> ModbusRateTable::identify() {
  uint16_t r[kRegisters - kModel];
  if (Status s = read(kModel, kRegisters - kModel, r); !s) return s.error();
  const auto text = [&](int from, int n) {
    std::string out;
    for (int i = 0; i < n; ++i) {
      const uint16_t w = r[from - kModel + i];
      for (char ch : {static_cast<char>(w >> 8), static_cast<char>(w & 0xFF)}) {
        if (ch) out += ch;
      }
    }
    return out;
  };
  return Identity{text(kModel, 16), text(kSerial, 8), text(kFirmware, 4)};
}

Result<TableAxisState> ModbusRateTable::state(int axis) {
  if (Status s = check_axis(axis); !s) return s.error();
  uint16_t r[7];
  if (Status s = read(axis * kAxisStride, 7, r); !s) return s.error();
  TableAxisState st;
  st.position_deg = get_float(r + kPosition, c_.word_order);
  st.rate_degps = get_float(r + kRate, c_.word_order);
  st.mode = static_cast<AxisMode>(std::min<uint16_t>(r[kMode], 3));
  const uint16_t b = r[kStatus];
  st.flags = {(b & kInPosition) != 0, (b & kAtRate) != 0,        (b & kMoving) != 0, (b & kHomed) != 0,
              (b & kFaultBit) != 0,   (b & kInterlockOpen) != 0, (b & kEstop) != 0,  (b & kWatchdogTripped) != 0};
  return st;
}

Status ModbusRateTable::home(int axis) {
  if (Status s = check_axis(axis); !s) return s;
  return command(axis, kHome);
}

Status ModbusRateTable::move_absolute(int axis, double position, double rate, double accel) {
  if (Status s = check_axis(axis); !s) return s;
  for (auto [what, v] : {std::pair{"position", position}, {"rate", rate}, {"acceleration", accel}}) {
    if (Status s = check_float(axis, what, v); !s) return s;
  }
  uint16_t r[6];
  put_float(r, static_cast<float>(position), c_.word_order);
  put_float(r + 2, static_cast<float>(rate), c_.word_order);
  put_float(r + 4, static_cast<float>(accel), c_.word_order);
  if (Status s = write(axis * kAxisStride + kTargetPosition, 6, r); !s) return s;
  return command(axis, kMoveAbsolute);
}

Status ModbusRateTable::move_relative(int axis, double delta, double rate, double accel) {
  if (Status s = check_axis(axis); !s) return s;
  // On the wire a relative move is an absolute one: writes are retried when a
  // reply is lost, and a repeated absolute move cannot move twice.
  Result<TableAxisState> st = state(axis);
  if (!st) return st.error();
  return move_absolute(axis, st->position_deg + delta, rate, accel);
}

Status ModbusRateTable::constant_rate(int axis, double rate, double accel) {
  if (Status s = check_axis(axis); !s) return s;
  for (auto [what, v] : {std::pair{"rate", rate}, {"acceleration", accel}}) {
    if (Status s = check_float(axis, what, v); !s) return s;
  }
  uint16_t r[4];
  put_float(r, static_cast<float>(rate), c_.word_order);
  put_float(r + 2, static_cast<float>(accel), c_.word_order);
  if (Status s = write(axis * kAxisStride + kTargetRate, 4, r); !s) return s;
  return command(axis, kConstantRate);
}

Status ModbusRateTable::stop(int axis) {
  if (Status s = check_axis(axis); !s) return s;
  return command(axis, kStop);
}

Status ModbusRateTable::keep_alive() {
  ++watchdog_;
  return write(kWatchdog, 1, &watchdog_);
}

Status ModbusRateTable::arm_watchdog(double timeout_s) {
  if (!(timeout_s >= 0.0 && timeout_s <= 60.0)) {
    return Error::bad_input("watchdog timeout " + std::to_string(timeout_s) + " s: must be 0 (off) to 60 s");
  }
  const auto ms = static_cast<uint16_t>(std::lround(timeout_s * 1000.0));
  if (Status s = keep_alive(); !s) return s;
  // 0 first: a controller that acts on a change of the register sees a
  // fresh arm (which clears a trip) even when the timeout is the same.
  const uint16_t off = 0;
  if (ms != 0) {
    if (Status s = write(kWatchdogTimeout, 1, &off); !s) return s;
  }
  return write(kWatchdogTimeout, 1, &ms);
}

}  // namespace ratebench::drivers
