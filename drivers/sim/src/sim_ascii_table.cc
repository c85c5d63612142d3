#include "ratebench/drivers_sim/sim_ascii_table.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <vector>

namespace ratebench::sim {

SimAsciiTable::SimAsciiTable(TableKinematics& table, LinkKind link, std::string identity)
    : table_(table),
      identity_(std::move(identity)),
      link_(link),
      vel_(static_cast<size_t>(table.axes()), 10.0),
      acl_(static_cast<size_t>(table.axes()), 10.0) {}

SimAsciiTable::~SimAsciiTable() { stop(); }

Status SimAsciiTable::start() {
  if (Status s = link_.open(); !s) return s;
  running_ = true;
  thread_ = std::thread([this] { serve(); });
  return Status::success();
}

void SimAsciiTable::stop() {
  if (running_.exchange(false) && thread_.joinable()) thread_.join();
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
  std::string buf;
  while (running_) {
    uint8_t b[512];
    const size_t n = link_.read(b, sizeof b, 20);
    if (n == 0) {
      if (!link_.has_client()) buf.clear();  // a new client starts afresh
      continue;
    }
    buf.append(reinterpret_cast<const char*>(b), n);
    for (size_t nl; (nl = buf.find('\n')) != std::string::npos;) {
      std::string line = buf.substr(0, nl);
      buf.erase(0, nl + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty()) continue;
      bool prompt = true;
      const std::string out = answer(line, &prompt);
      if (prompt) link_.write(out + "\r\n>\r\n");
    }
    if (buf.size() > 4096) buf.clear();  // garbage without line ends
  }
}

}  // namespace ratebench::sim
