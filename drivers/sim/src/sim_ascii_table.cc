#include "ratebench/drivers_sim/sim_ascii_table.h"

#include <chrono>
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
  if (cmd == "KAL") return table_.feed_watchdog(), "OK";
  if (cmd == "WDT") {
    int ms = -1;
    if (!(in >> ms) || ms < 0 || ms > 60000) return "ERR 3 value";
    table_.set_watchdog_timeout_ms(ms);
    return "OK";
  }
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
    return ok ? "OK" : "ERR 5 interlock open, e-stop or fault";
  }
  if (cmd == "JOG") {
    *prompt = false;  // JOG answers nothing, as real controllers do
    if (needs()) table_.constant_rate(k, v, acl_[static_cast<size_t>(k)]);  // a refusal shows in STA
    return "";
  }
  if (cmd == "HOM") return table_.home(k) ? "OK" : "ERR 5 interlock open, e-stop or fault";
  if (cmd == "STO") return table_.stop(k), "OK";
  const TableAxisState s = table_.state(k);
  if (cmd == "STA") {  // looking does not feed the watchdog
    const int bits = s.flags.in_position | s.flags.at_rate << 1 | s.flags.moving << 2 | s.flags.homed << 3 |
                     s.flags.fault << 4 | s.flags.interlock_open << 5 | s.flags.estop << 6 |
                     s.flags.watchdog_tripped << 7;
    return std::to_string(bits);
  }
  // The simulated axis settles exactly on its target, so any tolerance is
  // met once it is at rest.
  if (cmd == "MCO") return s.flags.in_position ? "1" : "0";
  if (cmd == "PPO") return std::snprintf(b, sizeof b, "%.6f", s.position_deg), b;
  if (cmd == "PVE") return std::snprintf(b, sizeof b, "%.6f", s.rate_degps), b;
  return "ERR 1 unknown command";
}

void SimAsciiTable::answer_next_with(const std::string& bytes) {
  std::lock_guard<std::mutex> l(next_mu_);
  next_answer_ = bytes;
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
      std::string out = answer(line, &prompt);
      {
        std::lock_guard<std::mutex> l(next_mu_);
        if (!next_answer_.empty()) out = std::move(next_answer_), next_answer_.clear();
      }
      if (garbage_) out = "\xFF\xFE\x80\x01 ?", prompt = true;
      if (const int ms = delay_next_ms_.exchange(0); ms > 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(ms));  // a slow controller, in wall time
      }
      if (prompt) link_.write(out + "\r\n>\r\n");
    }
    if (buf.size() > 4096) buf.clear();  // garbage without line ends
  }
}

}  // namespace ratebench::sim
