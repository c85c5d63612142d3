#pragma once
// A simulated rate table's Modbus front end: serves ratebench's register map
// (drivers/modbus_table.h) over Modbus TCP on loopback or Modbus RTU on a
// pseudo-terminal, through SimModbusServer (libmodbus's own server code). The
// physics is a TableKinematics shared with the other front ends.

#include <cstdint>
#include <memory>
#include <string>

#include "ratebench/core/result.h"
#include "ratebench/drivers/modbus_table.h"
#include "ratebench/drivers_sim/modbus_server.h"
#include "ratebench/drivers_sim/table_kinematics.h"

namespace ratebench::sim {

struct SimTableOptions {
  drivers::WordOrder word_order = drivers::WordOrder::kHighWordFirst;
  int unit_id = 1;
  std::string model = "RB-SIM-1291", serial = "SIM0001", firmware = "1.0";
  ModbusLink link = ModbusLink::kTcp;
};

class SimModbusTable {
 public:
  SimModbusTable(TableKinematics& table, const SimTableOptions& options);
  // Binds 127.0.0.1 on an ephemeral port (or opens a pty) and serves until stop().
  Status start();
  void stop() { server_.stop(); }
  int port() const { return server_.port(); }
  const std::string& device() const { return server_.device(); }
  SimModbusServer& server() { return server_; }

  void reply_exception_next(int code) { server_.reply_exception_next(code); }
  void drop_replies(int n) { server_.drop_replies(n); }
  void apply_then_drop_replies(int n) { server_.apply_then_drop_replies(n); }

 private:
  void publish(uint16_t* r);
  void execute_commands(uint16_t* r);

  TableKinematics& table_;
  SimTableOptions o_;
  SimModbusServer server_;
  uint16_t last_watchdog_ = 0;
  uint16_t last_timeout_ = 0;
};

}  // namespace ratebench::sim
