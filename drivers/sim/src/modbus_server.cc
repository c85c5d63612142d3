#include "ratebench/drivers_sim/modbus_server.h"

#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

namespace ratebench::sim {

namespace {
modbus_t* mb(void* p) { return static_cast<modbus_t*>(p); }
}  // namespace

SimModbusServer::SimModbusServer(ModbusLink link, int unit_id, int coils, int registers, Hook publish, Hook apply)
    : link_(link),
      unit_id_(unit_id),
      publish_(std::move(publish)),
      apply_(std::move(apply)),
      coils_(coils),
      registers_(registers) {}

SimModbusServer::~SimModbusServer() { stop(); }

const std::string& SimModbusServer::device() const {
  static const std::string none;
  return pty_ ? pty_->device() : none;
}

Status SimModbusServer::start() {
  mapping_ = modbus_mapping_new(coils_, 0, registers_, 0);
  if (!mapping_) return Error::fault("simulated Modbus device: cannot allocate its registers");
  if (link_ == ModbusLink::kTcp) {
    ctx_ = modbus_new_tcp("127.0.0.1", 0);  // loopback only
    if (!ctx_) return Error::fault("simulated Modbus device: cannot create the server");
    listen_fd_ = modbus_tcp_listen(mb(ctx_), 4);
    if (listen_fd_ < 0)
      return Error::fault(std::string("simulated Modbus device: cannot listen: ") + modbus_strerror(errno));
    sockaddr_in addr{};
    socklen_t len = sizeof addr;
    getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
    port_ = ntohs(addr.sin_port);
  } else {
    pty_ = std::make_unique<SimEndpoint>(LinkKind::kPty);
    if (Status s = pty_->open(); !s) return s;
    // The context only frames RTU; its "serial port" is the pty master.
    ctx_ = modbus_new_rtu(pty_->device().c_str(), 115200, 'N', 8, 1);
    if (!ctx_) return Error::fault("simulated Modbus device: cannot create the RTU server");
    modbus_set_socket(mb(ctx_), pty_->pty_master_fd());
  }
  modbus_set_slave(mb(ctx_), unit_id_);
  publish_(*mapping_);
  running_ = true;
  thread_ = std::thread([this] { link_ == ModbusLink::kTcp ? serve_tcp() : serve_rtu(); });
  return Status::success();
}

void SimModbusServer::stop() {
  if (running_.exchange(false) && thread_.joinable()) thread_.join();
  if (listen_fd_ >= 0) close(listen_fd_), listen_fd_ = -1;
  if (ctx_) {
    if (link_ == ModbusLink::kRtu) modbus_set_socket(mb(ctx_), -1);  // the pty is the endpoint's to close
    modbus_free(mb(ctx_)), ctx_ = nullptr;
  }
  if (mapping_) modbus_mapping_free(mapping_), mapping_ = nullptr;
}

void SimModbusServer::answer(const uint8_t* query, int n) {
  publish_(*mapping_);
  const int h = modbus_get_header_length(mb(ctx_));
  if (apply_then_drop_ > 0 && n > h + 6 && query[h] == MODBUS_FC_WRITE_MULTIPLE_REGISTERS) {
    // The write takes effect and its reply is lost: the client sees a
    // timeout for a command the controller has carried out.
    --apply_then_drop_;
    const int address = query[h + 1] << 8 | query[h + 2], count = query[h + 3] << 8 | query[h + 4];
    for (int i = 0; i < count && address + i < mapping_->nb_registers && h + 6 + 2 * i + 1 < n; ++i) {
      mapping_->tab_registers[address + i] =
          static_cast<uint16_t>(query[h + 6 + 2 * i] << 8 | query[h + 6 + 2 * i + 1]);
    }
    apply_(*mapping_);
    return;
  }
  if (drop_replies_ > 0) {
    --drop_replies_;  // no reply: the client times out
  } else if (const int e = exception_next_.exchange(0); e != 0) {
    modbus_reply_exception(mb(ctx_), query, static_cast<unsigned>(e));
  } else {
    modbus_reply(mb(ctx_), query, n, mapping_);
    apply_(*mapping_);
  }
}

void SimModbusServer::serve_tcp() {
  std::vector<int> clients;
  uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
  while (running_) {
    if (drop_connections_.exchange(false)) {
      for (int c : clients) close(c);
      clients.clear();
    }
    fd_set set;
    FD_ZERO(&set);
    FD_SET(listen_fd_, &set);
    int maxfd = listen_fd_;
    for (int c : clients) FD_SET(c, &set), maxfd = std::max(maxfd, c);
    timeval tv{0, 20000};
    if (select(maxfd + 1, &set, nullptr, nullptr, &tv) <= 0) continue;
    if (FD_ISSET(listen_fd_, &set)) {
      const int c = accept(listen_fd_, nullptr, nullptr);
      if (c >= 0 && silent_)
        close(c);
      else if (c >= 0)
        clients.push_back(c);
    }
    for (size_t i = 0; i < clients.size();) {
      const int c = clients[i];
      if (!FD_ISSET(c, &set)) {
        ++i;
        continue;
      }
      modbus_set_socket(mb(ctx_), c);
      const int n = modbus_receive(mb(ctx_), query);
      if (n <= 0 || silent_) {  // closed or broken connection, or a device gone
        close(c);
        clients.erase(clients.begin() + static_cast<long>(i));
        continue;
      }
      answer(query, n);
      ++i;
    }
  }
  for (int c : clients) close(c);
}

void SimModbusServer::serve_rtu() {
  uint8_t query[MODBUS_RTU_MAX_ADU_LENGTH];
  const int fd = pty_->pty_master_fd();
  while (running_) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 20) != 1) continue;
    const int n = modbus_receive(mb(ctx_), query);
    if (n <= 0) {  // a garbled frame (bad CRC) or one for another unit: no answer, as on a real bus
      modbus_flush(mb(ctx_));
      continue;
    }
    if (silent_) continue;
    answer(query, n);
  }
}

}  // namespace ratebench::sim
