#include "ratebench/drivers_sim/endpoint.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pty.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace ratebench::sim {

SimEndpoint::~SimEndpoint() {
  for (int fd : {client_fd_, listen_fd_, master_fd_, slave_fd_}) {
    if (fd >= 0) close(fd);
  }
}

Status SimEndpoint::open() {
  if (kind_ == LinkKind::kPty) {
    termios raw{};
    cfmakeraw(&raw);
    if (openpty(&master_fd_, &slave_fd_, nullptr, &raw, nullptr) != 0) {
      return Error::fault(std::string("simulated lab: cannot open a pseudo-terminal: ") + std::strerror(errno));
    }
    // The slave stays open here too, so the master never sees a hang-up
    // when a driver closes its side.
    device_ = ttyname(slave_fd_);
    fcntl(master_fd_, F_SETFL, fcntl(master_fd_, F_GETFL) | O_NONBLOCK);
    return Status::success();
  }
  listen_fd_ = socket(AF_INET, SOCK_STREAM, 0);
  const int one = 1;
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // loopback only
  if (bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || listen(listen_fd_, 4) != 0) {
    return Error::fault(std::string("simulated lab: cannot listen on 127.0.0.1: ") + std::strerror(errno));
  }
  socklen_t len = sizeof addr;
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  return Status::success();
}

std::string SimEndpoint::address() const {
  return kind_ == LinkKind::kPty ? device_ : "127.0.0.1:" + std::to_string(port_);
}

bool SimEndpoint::accept_client(int timeout_ms) {
  if (client_fd_ >= 0) return true;
  pollfd p{listen_fd_, POLLIN, 0};
  if (poll(&p, 1, timeout_ms) != 1) return false;
  client_fd_ = accept(listen_fd_, nullptr, nullptr);
  if (client_fd_ < 0) return false;
  const int one = 1;
  setsockopt(client_fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  fcntl(client_fd_, F_SETFL, fcntl(client_fd_, F_GETFL) | O_NONBLOCK);
  return true;
}

void SimEndpoint::drop_client() {
  if (client_fd_ >= 0) close(client_fd_), client_fd_ = -1;
}

bool SimEndpoint::has_client() {
  if (disconnected_) {
    if (kind_ == LinkKind::kTcp) drop_client();
    return false;
  }
  // A client that has gone (its process ended) is dropped before the next
  // write, not after: else that write, such as an IMU's power-on
  // identification, would go to the dead connection instead of the next client.
  if (kind_ == LinkKind::kTcp && client_fd_ >= 0) {
    pollfd q{client_fd_, POLLRDHUP, 0};
    if (poll(&q, 1, 0) == 1 && (q.revents & (POLLRDHUP | POLLHUP | POLLERR))) drop_client();
  }
  return kind_ == LinkKind::kPty || accept_client(0);
}

// Only the flag: the client's descriptor belongs to the instrument's thread,
// which drops the client at its next read or write (closing it here, from
// the fault thread, raced with that thread's poll on it).
void SimEndpoint::set_disconnected(bool refuse) { disconnected_ = refuse; }

size_t SimEndpoint::read(uint8_t* out, size_t n, int timeout_ms) {
  if (disconnected_) {
    if (kind_ == LinkKind::kTcp) {
      drop_client();
      // Refuse newcomers too: accept and close at once.
      pollfd p{listen_fd_, POLLIN, 0};
      if (poll(&p, 1, timeout_ms) == 1) close(accept(listen_fd_, nullptr, nullptr));
    } else {
      poll(nullptr, 0, timeout_ms);
      uint8_t sink[256];  // the cable is pulled: what the driver sends is lost
      while (::read(master_fd_, sink, sizeof sink) > 0) {
      }
    }
    return 0;
  }
  int fd = master_fd_;
  if (kind_ == LinkKind::kTcp) {
    if (!accept_client(timeout_ms)) return 0;
    fd = client_fd_;
  }
  pollfd p{fd, POLLIN, 0};
  if (poll(&p, 1, timeout_ms) != 1) return 0;
  const ssize_t got = ::read(fd, out, n);
  if (got <= 0) {
    if (kind_ == LinkKind::kTcp && (got == 0 || errno != EAGAIN)) drop_client();
    return 0;
  }
  return static_cast<size_t>(got);
}

bool SimEndpoint::write(const uint8_t* p, size_t n, std::mutex* gate_mu, const std::function<bool()>& gate) {
  if (!has_client()) return dropped_ += n, false;
  const int fd = kind_ == LinkKind::kTcp ? client_fd_ : master_fd_;
  size_t off = 0;
  MonotonicClock wall;
  const int64_t give_up_ns = wall.now_ns() + int64_t{kSlowClientWait_ms} * 1'000'000;
  while (off < n) {
    ssize_t w = 0;
    {
      std::unique_lock<std::mutex> l;
      if (gate_mu) l = std::unique_lock<std::mutex>(*gate_mu);
      if (gate && !gate()) return false;  // the device went off: the rest is never sent
      w = kind_ == LinkKind::kTcp ? ::send(fd, p + off, n - off, MSG_NOSIGNAL | MSG_DONTWAIT)
                                  : ::write(fd, p + off, n - off);
    }
    if (w > 0) {
      off += static_cast<size_t>(w);
      continue;
    }
    if (errno != EAGAIN && errno != EWOULDBLOCK) {
      if (kind_ == LinkKind::kTcp) drop_client();
      break;
    }
    if (on_backpressure_) on_backpressure_();
    const int64_t left_ms = (give_up_ns - wall.now_ns()) / 1'000'000;
    if (left_ms <= 0) break;  // the client does not keep up: drop the rest
    pollfd q{fd, POLLOUT, 0};
    poll(&q, 1, static_cast<int>(std::min<int64_t>(left_ms, 50)));
  }
  dropped_ += n - off;
  return off == n;
}

}  // namespace ratebench::sim
