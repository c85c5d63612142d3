#include "ratebench/drivers_sim/sim_modbus_table.h"

#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

namespace ratebench::sim {

using namespace drivers::modbus_map;

namespace {
modbus_t* mb(void* p) { return static_cast<modbus_t*>(p); }
modbus_mapping_t* map(void* p) { return static_cast<modbus_mapping_t*>(p); }
}  // namespace

SimModbusTable::SimModbusTable(TableKinematics& table, const SimTableOptions& o) : table_(table), o_(o) {}

SimModbusTable::~SimModbusTable() { stop(); }

Status SimModbusTable::start() {
  ctx_ = modbus_new_tcp("127.0.0.1", 0);  // loopback only
  mapping_ = modbus_mapping_new(0, 0, kRegisters, 0);
  if (!ctx_ || !mapping_) return Error::fault("simulated table: cannot create the Modbus server");
  modbus_set_slave(mb(ctx_), o_.unit_id);
  listen_fd_ = modbus_tcp_listen(mb(ctx_), 4);
  if (listen_fd_ < 0) return Error::fault(std::string("simulated table: cannot listen: ") + modbus_strerror(errno));
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  uint16_t* r = map(mapping_)->tab_registers;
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
  publish();
  running_ = true;
  thread_ = std::thread([this] { serve(); });
  return Status::success();
}

void SimModbusTable::stop() {
  if (running_.exchange(false) && thread_.joinable()) thread_.join();
  if (listen_fd_ >= 0) close(listen_fd_), listen_fd_ = -1;
  if (mapping_) modbus_mapping_free(map(mapping_)), mapping_ = nullptr;
  if (ctx_) modbus_free(mb(ctx_)), ctx_ = nullptr;
}

void SimModbusTable::publish() {
  uint16_t* r = map(mapping_)->tab_registers;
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
    base[kStatus] = b;
    base[kFault] = table_.fault_code(k);
  }
}

void SimModbusTable::execute_commands() {
  uint16_t* r = map(mapping_)->tab_registers;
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

void SimModbusTable::serve() {
  std::vector<int> clients;
  uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
  while (running_) {
    fd_set set;
    FD_ZERO(&set);
    FD_SET(listen_fd_, &set);
    int maxfd = listen_fd_;
    for (int c : clients) FD_SET(c, &set), maxfd = std::max(maxfd, c);
    timeval tv{0, 20000};
    if (select(maxfd + 1, &set, nullptr, nullptr, &tv) <= 0) continue;
    if (FD_ISSET(listen_fd_, &set)) {
      const int c = accept(listen_fd_, nullptr, nullptr);
      if (c >= 0) clients.push_back(c);
    }
    for (size_t i = 0; i < clients.size();) {
      const int c = clients[i];
      if (!FD_ISSET(c, &set)) {
        ++i;
        continue;
      }
      modbus_set_socket(mb(ctx_), c);
      const int n = modbus_receive(mb(ctx_), query);
      if (n <= 0) {  // closed or broken connection
        close(c);
        clients.erase(clients.begin() + static_cast<long>(i));
        continue;
      }
      publish();
      if (drop_replies_ > 0) {
        --drop_replies_;  // no reply: the client times out
      } else if (const int e = exception_next_.exchange(0); e != 0) {
        modbus_reply_exception(mb(ctx_), query, static_cast<unsigned>(e));
      } else {
        modbus_reply(mb(ctx_), query, n, map(mapping_));
        execute_commands();
        publish();
      }
      ++i;
    }
  }
  for (int c : clients) close(c);
}

}  // namespace ratebench::sim
