#include "ratebench/drivers/stream.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <libserialport.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "ratebench/core/clock.h"

namespace ratebench::drivers {

namespace {

class TcpStream final : public ByteStream {
 public:
  TcpStream(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}
  ~TcpStream() override { close(fd_); }

  Result<size_t> read(std::span<uint8_t> out, int timeout_ms) override {
    pollfd p{fd_, POLLIN, 0};
    // A caught signal (a stop request) interrupts the wait: not a fault; the
    // caller sees 0 bytes and its stop request.
    const int r = poll(&p, 1, timeout_ms);
    if (r < 0 && errno == EINTR) return size_t{0};
    if (r < 0) return Error::fault(name_ + ": " + std::strerror(errno));
    if (r == 0) return size_t{0};
    ssize_t n = recv(fd_, out.data(), out.size(), 0);
    while (n < 0 && errno == EINTR) n = recv(fd_, out.data(), out.size(), 0);
    if (n == 0) return Error::fault(name_ + ": the instrument closed the connection");
    if (n < 0) return Error::fault(name_ + ": " + std::strerror(errno));
    return static_cast<size_t>(n);
  }

  Status write(std::span<const uint8_t> bytes) override {
    size_t off = 0;
    while (off < bytes.size()) {
      const ssize_t n = send(fd_, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return Error::fault(name_ + ": sending: " + std::strerror(errno));
      off += static_cast<size_t>(n);
    }
    return Status::success();
  }

  void flush_input() override {
    uint8_t b[4096];
    while (recv(fd_, b, sizeof b, MSG_DONTWAIT) > 0) {
    }
  }
  const std::string& name() const override { return name_; }

 private:
  int fd_;
  std::string name_;
};

class SerialStream final : public ByteStream {
 public:
  SerialStream(sp_port* port, std::string name) : port_(port), name_(std::move(name)) {}
  ~SerialStream() override {
    sp_close(port_);
    sp_free_port(port_);
  }

  Result<size_t> read(std::span<uint8_t> out, int timeout_ms) override {
    // Wait for the first byte, then take whatever else is already there
    // (libserialport reads a timeout of 0 as "forever": no wait is a
    // non-blocking read).
    sp_return n = timeout_ms <= 0
                      ? sp_nonblocking_read(port_, out.data(), out.size())
                      : sp_blocking_read_next(port_, out.data(), out.size(), static_cast<unsigned>(timeout_ms));
    if (n < 0) return fault("reading");
    if (n > 0 && static_cast<size_t>(n) < out.size()) {
      const sp_return more = sp_nonblocking_read(port_, out.data() + n, out.size() - static_cast<size_t>(n));
      if (more > 0) n = static_cast<sp_return>(n + more);
    }
    return static_cast<size_t>(n);
  }

  Status write(std::span<const uint8_t> bytes) override {
    const sp_return n = sp_blocking_write(port_, bytes.data(), bytes.size(), 1000);
    if (n < 0) return fault("writing");
    if (static_cast<size_t>(n) != bytes.size()) return Error::fault(name_ + ": write timed out");
    return Status::success();
  }

  void flush_input() override { sp_flush(port_, SP_BUF_INPUT); }
  const std::string& name() const override { return name_; }

 private:
  Error fault(const char* what) const {
    char* msg = sp_last_error_message();
    Error e = Error::fault(name_ + ": " + what + ": " + (msg ? msg : "error"));
    sp_free_error_message(msg);
    return e;
  }
  sp_port* port_;
  std::string name_;
};

}  // namespace

Result<std::unique_ptr<ByteStream>> open_tcp(const TcpConfig& c) {
  const std::string name = "tcp " + c.host + ":" + std::to_string(c.port);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(c.port));
  if (inet_pton(AF_INET, c.host.c_str(), &addr.sin_addr) != 1) {
    return Error::bad_input(name + ": host is not an IPv4 address");
  }
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return Error::fault(name + ": " + std::strerror(errno));
  // Connect with a timeout: a non-blocking connect, then poll.
  fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
  int rc = connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr);
  if (rc != 0 && errno == EINPROGRESS) {
    pollfd p{fd, POLLOUT, 0};
    rc = poll(&p, 1, c.connect_timeout_ms) == 1 ? 0 : -1;
    int err = rc == 0 ? 0 : ETIMEDOUT;
    socklen_t len = sizeof err;
    if (rc == 0) getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
    if (err != 0) errno = err, rc = -1;
  }
  if (rc != 0) {
    const std::string why = std::strerror(errno);
    close(fd);
    return Error::fault(name + ": cannot connect: " + why);
  }
  fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  const int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  // A peer that stops reading must not block a send for ever.
  const timeval send_timeout{2, 0};
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &send_timeout, sizeof send_timeout);
  return std::unique_ptr<ByteStream>(new TcpStream(fd, name));
}

Result<std::unique_ptr<ByteStream>> open_serial(const SerialConfig& c) {
  const std::string name = "serial " + c.device;
  sp_port* port = nullptr;
  if (sp_get_port_by_name(c.device.c_str(), &port) != SP_OK) {
    return Error::fault(name + ": no such serial port");
  }
  const auto fail = [&](const char* what) -> Error {
    char* msg = sp_last_error_message();
    Error e = Error::fault(name + ": " + what + ": " + (msg ? msg : "error"));
    sp_free_error_message(msg);
    sp_close(port);
    sp_free_port(port);
    return e;
  };
  if (sp_open(port, SP_MODE_READ_WRITE) != SP_OK) return fail("cannot open");
  const sp_parity parity = c.parity == Parity::kEven  ? SP_PARITY_EVEN
                           : c.parity == Parity::kOdd ? SP_PARITY_ODD
                                                      : SP_PARITY_NONE;
  if (sp_set_baudrate(port, c.baud) != SP_OK) return fail("cannot set the baud rate");
  if (sp_set_bits(port, c.bits) != SP_OK) return fail("cannot set the data bits");
  if (sp_set_parity(port, parity) != SP_OK) return fail("cannot set the parity");
  if (sp_set_stopbits(port, c.stop_bits) != SP_OK) return fail("cannot set the stop bits");
  if (sp_set_flowcontrol(port, SP_FLOWCONTROL_NONE) != SP_OK) return fail("cannot switch flow control off");
  sp_flush(port, SP_BUF_BOTH);
  return std::unique_ptr<ByteStream>(new SerialStream(port, name));
}

Result<std::string> read_line(ByteStream& s, std::string& pending, int timeout_ms) {
  // The answer timeout is the protocol's, in wall time (as the link's reads).
  MonotonicClock wall;
  const int64_t deadline_ns = wall.now_ns() + int64_t{timeout_ms} * 1'000'000;
  for (;;) {
    if (const size_t nl = pending.find('\n'); nl != std::string::npos) {
      std::string line = pending.substr(0, nl);
      pending.erase(0, nl + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      return line;
    }
    const int64_t left_ms = (deadline_ns - wall.now_ns()) / 1'000'000;
    if (left_ms <= 0) {
      return Error::fault(s.name() + ": no complete answer within " + std::to_string(timeout_ms) + " ms");
    }
    uint8_t b[512];
    Result<size_t> n = s.read(b, static_cast<int>(left_ms));
    if (!n) return n.error();
    pending.append(reinterpret_cast<const char*>(b), *n);
    if (pending.size() > 65536) {
      pending.clear();  // start afresh at the next line end
      return Error::fault(s.name() + ": a line longer than 64 KiB: not this protocol");
    }
  }
}

}  // namespace ratebench::drivers
