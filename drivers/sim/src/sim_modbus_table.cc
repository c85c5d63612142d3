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
constexpr double kHomeRate = 10.0, kHomeAccel = 20.0;
}  // namespace

SimModbusTable::SimModbusTable(Clock& clock, const SimTableOptions& o)
    : clock_(clock), o_(o), axes_(static_cast<size_t>(o.axes)) {}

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
  r[kAxes] = static_cast<uint16_t>(o_.axes);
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
  last_ns_ = watchdog_seen_ns_ = clock_.now_ns();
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

void SimModbusTable::set_interlock_open(bool open) {
  std::lock_guard<std::mutex> l(mu_);
  interlock_open_ = open;
  if (open) {
    for (auto& a : axes_) a.stopping = true, a.mode = 0;  // an open door stops the table
  }
}

void SimModbusTable::set_fault(uint16_t code) {
  std::lock_guard<std::mutex> l(mu_);
  for (auto& a : axes_) a.fault = code, a.stopping = true, a.mode = 0;
}

double SimModbusTable::position_deg(int axis) {
  std::lock_guard<std::mutex> l(mu_);
  advance_to(clock_.now_ns());
  return axes_[static_cast<size_t>(axis)].pos;
}

double SimModbusTable::rate_degps(int axis) {
  std::lock_guard<std::mutex> l(mu_);
  advance_to(clock_.now_ns());
  return axes_[static_cast<size_t>(axis)].rate;
}

void SimModbusTable::step(Axis& a, double dt) {
  double v_des = 0.0;
  if (a.stopping || a.mode == 0) {
    v_des = 0.0;
  } else if (a.mode == 2) {
    v_des = a.rate_cmd;
  } else {  // position or homing: trapezoid towards the target
    const double err = a.target - a.pos;
    v_des = std::copysign(std::min(a.vmax, std::sqrt(2.0 * a.accel * std::abs(err))), err);
  }
  const double dv = std::clamp(v_des - a.rate, -a.accel * dt, a.accel * dt);
  a.rate += dv;
  a.pos += a.rate * dt;
  if ((a.mode == 1 || a.mode == 3) && std::abs(a.target - a.pos) < 1e-4 && std::abs(a.rate) < a.accel * 2e-3) {
    a.pos = a.target;
    a.rate = 0.0;
    if (a.mode == 3) a.homed = true;
    a.mode = 0;
  }
  if (a.stopping && a.rate == 0.0) a.stopping = false;
}

void SimModbusTable::advance_to(int64_t t_ns) {
  const uint16_t* r = map(mapping_)->tab_registers;
  const uint16_t timeout_ms = r[kWatchdogTimeout];
  while (last_ns_ < t_ns) {
    const int64_t dt_ns = std::min<int64_t>(t_ns - last_ns_, 1'000'000);  // 1 ms steps
    last_ns_ += dt_ns;
    for (auto& a : axes_) step(a, static_cast<double>(dt_ns) * 1e-9);
    if (timeout_ms > 0 && last_ns_ - watchdog_seen_ns_ > int64_t{timeout_ms} * 1'000'000) {
      for (auto& a : axes_) {
        if (a.mode != 0) a.stopping = true, a.mode = 0;  // the controller host went quiet: stop
      }
    }
  }
}

void SimModbusTable::publish() {
  uint16_t* r = map(mapping_)->tab_registers;
  for (size_t k = 0; k < axes_.size(); ++k) {
    const Axis& a = axes_[k];
    uint16_t* base = r + static_cast<int>(k) * kAxisStride;
    drivers::put_float(base + kPosition, static_cast<float>(a.pos), o_.word_order);
    drivers::put_float(base + kRate, static_cast<float>(a.rate), o_.word_order);
    base[kMode] = a.mode;
    uint16_t b = 0;
    if (a.mode == 0 && a.rate == 0.0 && !a.stopping) b |= kInPosition;
    if (a.mode == 2 && std::abs(a.rate - a.rate_cmd) < 1e-6) b |= kAtRate;
    if (a.rate != 0.0) b |= kMoving;
    if (a.homed) b |= kHomed;
    if (a.fault) b |= kFaultBit;
    if (interlock_open_) b |= kInterlockOpen;
    base[kStatus] = b;
    base[kFault] = a.fault;
  }
}

void SimModbusTable::execute_commands() {
  uint16_t* r = map(mapping_)->tab_registers;
  if (r[kWatchdog] != last_watchdog_) last_watchdog_ = r[kWatchdog], watchdog_seen_ns_ = last_ns_;
  for (size_t k = 0; k < axes_.size(); ++k) {
    uint16_t* base = r + static_cast<int>(k) * kAxisStride;
    const uint16_t cmd = base[kCommand];
    if (!cmd) continue;
    base[kCommand] = 0;
    Axis& a = axes_[k];
    const double tp = drivers::get_float(base + kTargetPosition, o_.word_order);
    const double tr = drivers::get_float(base + kTargetRate, o_.word_order);
    const double ac = drivers::get_float(base + kAccel, o_.word_order);
    const bool blocked = interlock_open_ || a.fault != 0;
    switch (cmd) {
      case kMoveAbsolute:
      case kMoveRelative:
        if (blocked) break;
        a.target = cmd == kMoveAbsolute ? tp : a.pos + tp;
        a.vmax = std::abs(tr);
        a.accel = std::max(1e-6, ac);
        a.mode = 1, a.stopping = false;
        break;
      case kConstantRate:
        if (blocked) break;
        a.rate_cmd = tr;
        a.accel = std::max(1e-6, ac);
        a.mode = 2, a.stopping = false;
        break;
      case kHome:
        if (blocked) break;
        a.target = 0.0, a.vmax = kHomeRate, a.accel = kHomeAccel, a.mode = 3, a.stopping = false;
        break;
      case kStop:
        a.mode = 0, a.stopping = true;
        break;
      case kResetFault:
        a.fault = 0;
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
      std::lock_guard<std::mutex> l(mu_);
      advance_to(clock_.now_ns());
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
