#include "ratebench/drivers/power_relay.h"

namespace ratebench::drivers {

Result<std::unique_ptr<ModbusRelay>> ModbusRelay::connect(const RelayConfig& c) {
  Result<std::unique_ptr<ModbusLink>> link = ModbusLink::open(c);
  if (!link) return link.error();
  std::unique_ptr<ModbusRelay> r(new ModbusRelay(c, std::move(*link)));
  if (Result<bool> state = r->get(); !state) return state.error();  // the coil must exist
  return r;
}

Status ModbusRelay::set(bool on) {
  if (Status s = link_->write_coil(c_.coil, on, coil_name()); !s) return s;
  Result<bool> now = get();  // read back: a relay that did not switch is a fault
  if (!now) return now.error();
  if (*now != on) return Error::fault(link_->name() + ": " + coil_name() + " did not switch " + (on ? "on" : "off"));
  return Status::success();
}

Result<bool> ModbusRelay::get() { return link_->read_coil(c_.coil, coil_name()); }

}  // namespace ratebench::drivers
