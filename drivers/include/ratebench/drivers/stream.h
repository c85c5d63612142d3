#pragma once
// Byte-stream transports for the instruments that speak serial protocols: a
// serial port (libserialport) or a TCP socket (a serial device server, or the
// simulated lab). The drivers above see only ByteStream, so one driver serves
// both. Every error names the endpoint.

#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "ratebench/core/result.h"

namespace ratebench::drivers {

class ByteStream {
 public:
  virtual ~ByteStream() = default;
  // Reads what is available, waiting up to timeout_ms for the first byte;
  // 0 bytes means the wait timed out. A closed or broken link is a fault.
  virtual Result<size_t> read(std::span<uint8_t> out, int timeout_ms) = 0;
  virtual Status write(std::span<const uint8_t> bytes) = 0;
  Status write(const std::string& s) {
    return write(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(s.data()), s.size()));
  }
  // Discards whatever is waiting to be read.
  virtual void flush_input() = 0;
  virtual const std::string& name() const = 0;  // "tcp 127.0.0.1:4001", "serial /dev/ttyUSB0"
};

enum class Parity { kNone, kEven, kOdd };

struct SerialConfig {
  std::string device;
  int baud = 115200;
  int bits = 8;
  Parity parity = Parity::kNone;
  int stop_bits = 1;
};

struct TcpConfig {
  std::string host = "127.0.0.1";
  int port = 0;
  int connect_timeout_ms = 2000;
};

Result<std::unique_ptr<ByteStream>> open_serial(const SerialConfig& config);
Result<std::unique_ptr<ByteStream>> open_tcp(const TcpConfig& config);

// Line framing shared by the line protocols: returns the next line without
// its CR LF, reading more into `pending` as needed; a fault when no line
// ends within timeout_ms.
Result<std::string> read_line(ByteStream& s, std::string& pending, int timeout_ms);

}  // namespace ratebench::drivers
