#pragma once
// The IMU's power switch: one coil of a Modbus I/O module (TCP or RTU).

#include <memory>

#include "ratebench/drivers/instruments.h"
#include "ratebench/drivers/modbus_link.h"

namespace ratebench::drivers {

struct RelayConfig : ModbusLinkConfig {
  int coil = 0;  // 0-based coil address
};

class ModbusRelay final : public PowerSwitch {
 public:
  static Result<std::unique_ptr<ModbusRelay>> connect(const RelayConfig& config);
  Status set(bool on) override;
  Result<bool> get() override;

 private:
  ModbusRelay(const RelayConfig& c, std::unique_ptr<ModbusLink> link) : c_(c), link_(std::move(link)) {}
  std::string coil_name() const { return "power coil " + std::to_string(c_.coil); }
  RelayConfig c_;
  std::unique_ptr<ModbusLink> link_;
};

}  // namespace ratebench::drivers
