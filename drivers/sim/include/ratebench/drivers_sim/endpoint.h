#pragma once
// Where a simulated instrument serves its serial protocol: a TCP listener on
// 127.0.0.1 (one client at a time, as a serial device server allows), or a
// pseudo-terminal whose slave side a driver opens as a serial port. The
// instrument thread reads requests and writes its output through here;
// output that a client does not take within kSlowClientWait_ms of wall time
// is dropped and counted, as a real device's transmit buffer overflows. The
// wait is long: a reader on a loaded machine may be held up for a second or
// more, and a test of the drivers must not see that as the device's loss.

#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <utility>

#include "ratebench/core/clock.h"
#include "ratebench/core/result.h"

namespace ratebench::sim {

enum class LinkKind { kTcp, kPty };

class SimEndpoint {
 public:
  static constexpr int kSlowClientWait_ms = 10'000;
  explicit SimEndpoint(LinkKind kind) : kind_(kind) {}
  ~SimEndpoint();
  SimEndpoint(const SimEndpoint&) = delete;
  SimEndpoint& operator=(const SimEndpoint&) = delete;

  Status open();
  LinkKind kind() const { return kind_; }
  int port() const { return port_; }                     // TCP
  const std::string& device() const { return device_; }  // pty slave path
  int pty_master_fd() const { return master_fd_; }       // for libmodbus RTU
  std::string address() const;                           // for messages

  // Waits up to timeout_ms for bytes from the client (TCP: accepting one
  // first). 0 on a timeout, no client, or a client that left.
  size_t read(uint8_t* out, size_t n, int timeout_ms);
  // Sends to the client; false (and the bytes counted as dropped) when there
  // is none or it does not keep up. With a gate, each send happens under
  // *gate_mu and only while gate() holds: a device that loses power stops
  // sending at once, even in the middle of a write a slow client held up
  // (those bytes are not counted as dropped: nothing was there to send them).
  bool write(const uint8_t* p, size_t n, std::mutex* gate_mu = nullptr, const std::function<bool()>& gate = {});
  bool write(const std::string& s) { return write(reinterpret_cast<const uint8_t*>(s.data()), s.size()); }
  bool has_client();
  // A pulled cable: the TCP client is dropped and none accepted while
  // `refuse` holds; on a pty nothing is read or sent meanwhile. Any thread
  // may call it; the descriptors are touched only by the thread that reads
  // and writes (the drop happens at its next read, write or has_client).
  void set_disconnected(bool refuse);
  uint64_t bytes_dropped() const { return dropped_; }
  // Called from the writing thread whenever the client's buffer is full:
  // a paced lab (core/clock.h) slows down for a reader that falls behind.
  // Set before the instrument thread starts.
  void set_on_backpressure(std::function<void()> f) { on_backpressure_ = std::move(f); }

 private:
  bool accept_client(int timeout_ms);
  void drop_client();
  std::function<void()> on_backpressure_;

  LinkKind kind_;
  int listen_fd_ = -1, client_fd_ = -1;
  int master_fd_ = -1, slave_fd_ = -1;
  int port_ = 0;
  std::string device_;
  std::atomic<bool> disconnected_{false};
  std::atomic<uint64_t> dropped_{0};
};

}  // namespace ratebench::sim
