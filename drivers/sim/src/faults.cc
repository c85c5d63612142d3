#include "ratebench/drivers_sim/faults.h"

#include <fast_float/fast_float.h>

#include <cmath>
#include <sstream>

#include "ratebench/config/quantity.h"

namespace ratebench::sim {

namespace {
struct Named {
  const char* name;
  FaultKind kind;
  double default_value;
  bool probability;
};
const Named kFaults[] = {
    {"modbus.timeout", FaultKind::kModbusTimeout, 0.0, false},
    {"modbus.exception", FaultKind::kModbusException, 4.0, false},
    {"modbus.drop", FaultKind::kModbusDrop, 0.0, false},
    {"table.disconnect", FaultKind::kTableDisconnect, 0.0, false},
    {"table.fault", FaultKind::kTableFault, 12.0, false},
    {"interlock", FaultKind::kInterlock, 0.0, false},
    {"estop", FaultKind::kEstop, 0.0, false},
    {"table.watchdog", FaultKind::kWatchdogTrip, 0.0, false},
    {"table.garbage", FaultKind::kTableGarbage, 0.0, false},
    {"imu.disconnect", FaultKind::kImuDisconnect, 0.0, false},
    {"imu.garbage", FaultKind::kImuGarbage, 0.01, true},
    {"imu.crc", FaultKind::kImuCrc, 0.001, true},
    {"imu.drop", FaultKind::kImuDrop, 0.001, true},
    {"level.disconnect", FaultKind::kLevelDisconnect, 0.0, false},
    {"level.garbage", FaultKind::kLevelGarbage, 0.05, true},
    {"power.disconnect", FaultKind::kPowerDisconnect, 0.0, false},
};
}  // namespace

Result<std::vector<Fault>> parse_faults(const std::string& spec) {
  std::vector<Fault> out;
  std::stringstream in(spec);
  std::string item;
  int index = 0;
  while (std::getline(in, item, ',')) {
    ++index;
    const std::string where = "--faults item " + std::to_string(index) + " \"" + item + "\": ";
    if (item.empty()) return Error::bad_input(where + "empty item");
    std::string head = item, when;
    if (const size_t at = item.find('@'); at != std::string::npos)
      head = item.substr(0, at), when = item.substr(at + 1);
    std::string name = head, value;
    if (const size_t eq = head.find('='); eq != std::string::npos)
      name = head.substr(0, eq), value = head.substr(eq + 1);
    const Named* named = nullptr;
    for (const Named& n : kFaults) {
      if (name == n.name) named = &n;
    }
    if (!named) {
      std::string list;
      for (const Named& n : kFaults) list += (list.empty() ? "" : ", ") + std::string(n.name);
      return Error::bad_input(where + "unknown fault \"" + name + "\" (known: " + list + ")");
    }
    Fault f{named->kind, named->default_value};
    if (!value.empty()) {
      const auto r = fast_float::from_chars(value.data(), value.data() + value.size(), f.value);
      if (r.ec != std::errc() || r.ptr != value.data() + value.size() || !std::isfinite(f.value) || f.value < 0.0) {
        return Error::bad_input(where + "value \"" + value + "\" must be a non-negative number");
      }
      if (named->probability && f.value > 1.0) return Error::bad_input(where + "a probability must be 0 to 1");
    }
    if (!when.empty()) {
      std::string start = when, duration;
      if (const size_t plus = when.find('+'); plus != std::string::npos) {
        start = when.substr(0, plus), duration = when.substr(plus + 1);
      }
      Result<double> s = config::parse_quantity(start, config::Dimension::kTime);
      if (!s) return Error::bad_input(where + "start: " + s.error().message);
      f.start_s = *s;
      if (!duration.empty()) {
        Result<double> d = config::parse_quantity(duration, config::Dimension::kTime);
        if (!d) return Error::bad_input(where + "duration: " + d.error().message);
        if (*d <= 0.0) return Error::bad_input(where + "duration must be positive");
        f.duration_s = *d;
      }
    }
    out.push_back(f);
  }
  return out;
}

}  // namespace ratebench::sim
