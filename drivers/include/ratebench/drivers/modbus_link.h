#pragma once
// One Modbus connection, TCP or RTU (libmodbus), shared by every Modbus
// driver (the rate table, the power relay's I/O module): connection with a
// timeout, retries of timed-out requests, reconnection after a dropped link,
// and errors that name the endpoint, the unit and the register.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "ratebench/core/result.h"

struct _modbus;

namespace ratebench::drivers {

enum class ModbusTransport { kTcp, kRtu };

struct ModbusLinkConfig {
  ModbusTransport transport = ModbusTransport::kTcp;
  std::string host = "127.0.0.1";  // TCP
  int port = 502;
  std::string device;  // RTU: the serial port
  int baud = 115200;
  char parity = 'N';  // 'N', 'E' or 'O'
  int unit_id = 1;
  int timeout_ms = 500;
  int retries = 2;  // a timed-out or dropped request is retried this often
};

class ModbusLink {
 public:
  static Result<std::unique_ptr<ModbusLink>> open(const ModbusLinkConfig& config);
  ~ModbusLink();

  // `what` names the register in messages ("axis 1 status (register 37)").
  Status read_registers(int address, int count, uint16_t* out, const std::string& what);
  Status write_registers(int address, int count, const uint16_t* in, const std::string& what);
  Result<bool> read_coil(int address, const std::string& what);
  Status write_coil(int address, bool on, const std::string& what);
  const std::string& name() const { return name_; }  // "modbus tcp 127.0.0.1:502 unit 1"

 private:
  void bound_sends();
  explicit ModbusLink(const ModbusLinkConfig& c);
  Status attempt(const std::function<bool()>& request, const char* verb, const std::string& what);

  ModbusLinkConfig c_;
  std::string name_;
  _modbus* ctx_ = nullptr;
};

}  // namespace ratebench::drivers
