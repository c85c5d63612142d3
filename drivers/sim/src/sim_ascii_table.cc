#include "ratebench/drivers_sim/sim_ascii_table.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <vector>

namespace ratebench::sim {

SimAsciiTable::SimAsciiTable(TableKinematics& table, std::string identity)
    : table_(table),
      identity_(std::move(identity)),
      vel_(static_cast<size_t>(table.axes()), 10.0),
      acl_(static_cast<size_t>(table.axes()), 10.0) {}

SimAsciiTable::~SimAsciiTable() { stop(); }

Status SimAsciiTable::start() {
  listen_fd_ = socket(AF_INET, SOCK_STREAM, 0);
  const int one = 1;
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // loopback only
  if (bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || listen(listen_fd_, 4) != 0) {
    return Error::fault("simulated ASCII table: cannot listen on 127.0.0.1");
  }
  socklen_t len = sizeof addr;
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  running_ = true;
  thread_ = std::thread([this] { serve(); });
  return Status::success();
}

void SimAsciiTable::stop() {
  if (running_.exchange(false) && thread_.joinable()) thread_.join();
  if (listen_fd_ >= 0) close(listen_fd_), listen_fd_ = -1;
}

std::string SimAsciiTable::answer(const std::string& line, bool* prompt) {
  std::istringstream in(line);
  std::string cmd;
  in >> cmd;
  *prompt = true;
  if (cmd == "IDN") return identity_;
  int axis = 0;
  if (!(in >> axis) || axis < 1 || axis > table_.axes()) return "ERR 2 bad axis";
  const int k = axis - 1;
  double v = 0.0;
  const bool has_value = static_cast<bool>(in >> v);
  const auto needs = [&]() { return has_value && std::isfinite(v); };
  char b[64];
  if (cmd == "VEL") return needs() ? (vel_[static_cast<size_t>(k)] = std::abs(v), "OK") : "ERR 3 value";
  if (cmd == "ACL") return needs() && v > 0 ? (acl_[static_cast<size_t>(k)] = v, "OK") : "ERR 3 value";
  if (cmd == "MOV" || cmd == "RMO") {
    if (!needs()) return "ERR 3 value";
    const bool ok = cmd == "MOV"
                        ? table_.move_absolute(k, v, vel_[static_cast<size_t>(k)], acl_[static_cast<size_t>(k)])
                        : table_.move_relative(k, v, vel_[static_cast<size_t>(k)], acl_[static_cast<size_t>(k)]);
    return ok ? "OK" : "ERR 5 interlock open or fault";
  }
  if (cmd == "JOG") {
    *prompt = false;  // JOG answers nothing, as real controllers do
    if (needs()) table_.constant_rate(k, v, acl_[static_cast<size_t>(k)]);
    return "";
  }
  if (cmd == "HOM") return table_.home(k) ? "OK" : "ERR 5 interlock open or fault";
  if (cmd == "STO") return table_.stop(k), "OK";
  const TableAxisState s = table_.state(k);
  if (cmd == "STA") {
    table_.feed_watchdog();
    const int bits = s.flags.in_position | s.flags.at_rate << 1 | s.flags.moving << 2 | s.flags.homed << 3 |
                     s.flags.fault << 4 | s.flags.interlock_open << 5 | s.flags.estop << 6;
    return std::to_string(bits);
  }
  // The simulated axis settles exactly on its target, so any tolerance is
  // met once it is at rest.
  if (cmd == "MCO") return s.flags.in_position ? "1" : "0";
  if (cmd == "PPO") return std::snprintf(b, sizeof b, "%.6f", s.position_deg), b;
  if (cmd == "PVE") return std::snprintf(b, sizeof b, "%.6f", s.rate_degps), b;
  return "ERR 1 unknown command";
}

void SimAsciiTable::serve() {
  std::vector<std::pair<int, std::string>> clients;
  while (running_) {
    std::vector<pollfd> fds{{listen_fd_, POLLIN, 0}};
    for (const auto& c : clients) fds.push_back({c.first, POLLIN, 0});
    if (poll(fds.data(), fds.size(), 20) <= 0) continue;
    if (fds[0].revents & POLLIN) {
      const int c = accept(listen_fd_, nullptr, nullptr);
      if (c >= 0) clients.emplace_back(c, "");
    }
    for (size_t i = 1; i < fds.size(); ++i) {
      if (!(fds[i].revents & (POLLIN | POLLHUP))) continue;
      auto& [fd, buf] = clients[i - 1];
      char b[512];
      const ssize_t n = recv(fd, b, sizeof b, 0);
      if (n <= 0) {
        close(fd);
        fd = -1;
        continue;
      }
      buf.append(b, static_cast<size_t>(n));
      for (size_t nl; (nl = buf.find('\n')) != std::string::npos;) {
        std::string line = buf.substr(0, nl);
        buf.erase(0, nl + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) continue;
        bool prompt = true;
        const std::string out = answer(line, &prompt);
        if (prompt) {
          const std::string reply = out + "\r\n>\r\n";
          (void)::send(fd, reply.data(), reply.size(), MSG_NOSIGNAL);
        }
      }
    }
    std::erase_if(clients, [](const auto& c) { return c.first < 0; });
  }
  for (const auto& c : clients) close(c.first);
}

}  // namespace ratebench::sim
