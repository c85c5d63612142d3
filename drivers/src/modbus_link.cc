#include "ratebench/drivers/modbus_link.h"

#include <sys/socket.h>
#include <sys/time.h>

#include <modbus/modbus.h>

#include <cerrno>

namespace ratebench::drivers {

ModbusLink::ModbusLink(const ModbusLinkConfig& c) : c_(c) {
  name_ = c.transport == ModbusTransport::kTcp ? "modbus tcp " + c.host + ":" + std::to_string(c.port)
                                               : "modbus rtu " + c.device;
  name_ += " unit " + std::to_string(c.unit_id);
}

ModbusLink::~ModbusLink() {
  if (ctx_) {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
}

Result<std::unique_ptr<ModbusLink>> ModbusLink::open(const ModbusLinkConfig& c) {
  std::unique_ptr<ModbusLink> l(new ModbusLink(c));
  l->ctx_ = c.transport == ModbusTransport::kTcp ? modbus_new_tcp(c.host.c_str(), c.port)
                                                 : modbus_new_rtu(c.device.c_str(), c.baud, c.parity, 8, 1);
  if (!l->ctx_) return Error::bad_input(l->name_ + ": bad endpoint: " + modbus_strerror(errno));
  modbus_set_slave(l->ctx_, c.unit_id);
  modbus_set_response_timeout(l->ctx_, static_cast<uint32_t>(c.timeout_ms / 1000),
                              static_cast<uint32_t>((c.timeout_ms % 1000) * 1000));
  if (modbus_connect(l->ctx_) != 0) return Error::fault(l->name_ + ": cannot connect: " + modbus_strerror(errno));
  l->bound_sends();
  return l;
}

void ModbusLink::bound_sends() {
  // A peer that stops reading must not block a request for ever.
  if (c_.transport != ModbusTransport::kTcp) return;
  const timeval send_timeout{2, 0};
  setsockopt(modbus_get_socket(ctx_), SOL_SOCKET, SO_SNDTIMEO, &send_timeout, sizeof send_timeout);
}

Status ModbusLink::attempt(const std::function<bool()>& request, const char* verb, const std::string& what) {
  for (int attempt = 0;; ++attempt) {
    if (request()) return Status::success();
    const int e = errno;
    // A timeout or a dropped link may pass; an exception reply will not.
    // EINTR: a caught signal (a stop request) cut the wait short.
    const bool transient = e == EINTR || e == ETIMEDOUT || e == ECONNRESET || e == EPIPE || e == EBADF ||
                           e == ECONNREFUSED || e == EMBBADCRC || e == EMBBADDATA;
    if (!transient || attempt >= c_.retries) {
      std::string msg = name_ + ": " + verb + " " + what + ": ";
      const bool exception = e > MODBUS_ENOBASE && e <= EMBXGTAR;  // the device answered with an exception code
      if (exception) msg += "exception " + std::to_string(e - MODBUS_ENOBASE) + " (";
      msg += modbus_strerror(e);
      if (exception) msg += ")";
      if (transient) msg += " after " + std::to_string(attempt + 1) + " attempts";
      return Error::fault(msg);
    }
    modbus_flush(ctx_);
    if (e != EINTR && e != ETIMEDOUT && e != EMBBADCRC && e != EMBBADDATA) {  // the link broke: connect again
      modbus_close(ctx_);
      if (modbus_connect(ctx_) == 0) bound_sends();
    }
  }
}

Status ModbusLink::read_registers(int address, int count, uint16_t* out, const std::string& what) {
  return attempt([&] { return modbus_read_registers(ctx_, address, count, out) == count; }, "reading", what);
}

Status ModbusLink::write_registers(int address, int count, const uint16_t* in, const std::string& what) {
  return attempt([&] { return modbus_write_registers(ctx_, address, count, in) == count; }, "writing", what);
}

Result<bool> ModbusLink::read_coil(int address, const std::string& what) {
  uint8_t bit = 0;
  if (Status s = attempt([&] { return modbus_read_bits(ctx_, address, 1, &bit) == 1; }, "reading", what); !s) {
    return s.error();
  }
  return bit != 0;
}

Status ModbusLink::write_coil(int address, bool on, const std::string& what) {
  return attempt([&] { return modbus_write_bit(ctx_, address, on ? 1 : 0) == 1; }, "writing", what);
}

}  // namespace ratebench::drivers
