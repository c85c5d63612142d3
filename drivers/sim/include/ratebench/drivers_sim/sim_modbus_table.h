#pragma once
// A simulated rate table's Modbus front end: serves ratebench's register map
// (drivers/modbus_table.h) over Modbus TCP on loopback, through libmodbus's
// own server code, so the real driver is what tests exercise. The physics is
// a TableKinematics shared with the other front ends. Protocol faults can be
// injected: exception replies and lost replies (a timeout for the client).

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

#include "ratebench/core/result.h"
#include "ratebench/drivers/modbus_table.h"
#include "ratebench/drivers_sim/table_kinematics.h"

namespace ratebench::sim {

struct SimTableOptions {
  drivers::WordOrder word_order = drivers::WordOrder::kHighWordFirst;
  int unit_id = 1;
  std::string model = "RB-SIM-1291", serial = "SIM0001", firmware = "1.0";
};

class SimModbusTable {
 public:
  SimModbusTable(TableKinematics& table, const SimTableOptions& options);
  ~SimModbusTable();
  // Binds 127.0.0.1 on an ephemeral port and serves until stop().
  Status start();
  void stop();
  int port() const { return port_; }

  void reply_exception_next(int code) { exception_next_ = code; }
  void drop_replies(int n) { drop_replies_ = n; }

 private:
  void serve();
  void publish();
  void execute_commands();

  TableKinematics& table_;
  SimTableOptions o_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<int> exception_next_{0}, drop_replies_{0};
  int port_ = 0;
  int listen_fd_ = -1;
  void* ctx_ = nullptr;      // modbus_t*
  void* mapping_ = nullptr;  // modbus_mapping_t*
  uint16_t last_watchdog_ = 0;
  uint16_t last_timeout_ = 0;
};

}  // namespace ratebench::sim
