#pragma once
// A simulated rate table's ASCII front end (drivers/ascii_table.h's dialect)
// on a TCP socket bound to 127.0.0.1 or a pseudo-terminal, over a
// TableKinematics shared with the other front ends.

#include <atomic>
#include <mutex>
#include <string>
#include <thread>

#include "ratebench/core/result.h"
#include "ratebench/drivers_sim/endpoint.h"
#include "ratebench/drivers_sim/table_kinematics.h"

namespace ratebench::sim {

class SimAsciiTable {
 public:
  SimAsciiTable(TableKinematics& table, LinkKind link = LinkKind::kTcp,
                std::string identity = "RB-SIM-1291,SIM0001,1.0");
  ~SimAsciiTable();
  Status start();  // an ephemeral port on 127.0.0.1, or a pty
  void stop();
  int port() const { return link_.port(); }
  const std::string& device() const { return link_.device(); }
  SimEndpoint& link() { return link_; }
  // Faults a real controller shows: the next answer comes late (after ms of
  // wall time), or is replaced by these bytes (its prompt still follows).
  void delay_next_answer_ms(int ms) { delay_next_ms_ = ms; }
  void answer_next_with(const std::string& bytes);
  // While set, every answer is non-UTF-8 garbage (the commands still act).
  void set_garbage(bool on) { garbage_ = on; }

 private:
  void serve();
  std::string answer(const std::string& line, bool* prompt);

  TableKinematics& table_;
  std::string identity_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  SimEndpoint link_;
  std::vector<double> vel_, acl_;
  std::atomic<int> delay_next_ms_{0};
  std::atomic<bool> garbage_{false};
  std::mutex next_mu_;
  std::string next_answer_;  // with next_mu_; empty: none
};

}  // namespace ratebench::sim
