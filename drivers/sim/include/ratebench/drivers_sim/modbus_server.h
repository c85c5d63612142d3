#pragma once
// A simulated Modbus device: libmodbus's own server code on Modbus TCP
// (127.0.0.1) or Modbus RTU (a pseudo-terminal), so the real drivers are
// what tests exercise. The device's logic lives in two hooks: `publish`
// fills the registers and coils before each request is answered, `apply`
// acts on what a request wrote. Protocol faults can be injected: exception
// replies, lost replies (a timeout for the client) and dropped connections.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <thread>

#include "ratebench/core/result.h"
#include "ratebench/drivers_sim/endpoint.h"

typedef struct _modbus_mapping_t modbus_mapping_t;

namespace ratebench::sim {

enum class ModbusLink { kTcp, kRtu };

class SimModbusServer {
 public:
  using Hook = std::function<void(modbus_mapping_t&)>;
  SimModbusServer(ModbusLink link, int unit_id, int coils, int registers, Hook publish, Hook apply);
  ~SimModbusServer();
  Status start();
  void stop();
  int port() const { return port_; }  // TCP
  const std::string& device() const;  // RTU: the pty to open
  ModbusLink link() const { return link_; }

  void reply_exception_next(int code) { exception_next_ = code; }
  void drop_replies(int n) { drop_replies_ = n; }
  // The next n register writes are carried out, but their replies are lost.
  void apply_then_drop_replies(int n) { apply_then_drop_ = n; }
  void drop_connections() { drop_connections_ = true; }
  // While set, nothing is answered (a device that went away).
  void set_silent(bool silent) { silent_ = silent; }

 private:
  void serve_tcp();
  void serve_rtu();
  // Answers one received request, or not, as the injected faults say.
  void answer(const uint8_t* query, int n);

  ModbusLink link_;
  int unit_id_;
  Hook publish_, apply_;
  std::thread thread_;
  std::atomic<bool> running_{false}, drop_connections_{false}, silent_{false};
  std::atomic<int> exception_next_{0}, drop_replies_{0}, apply_then_drop_{0};
  int port_ = 0, listen_fd_ = -1;
  std::unique_ptr<SimEndpoint> pty_;
  void* ctx_ = nullptr;  // modbus_t*
  modbus_mapping_t* mapping_ = nullptr;
  int coils_, registers_;
};

}  // namespace ratebench::sim
