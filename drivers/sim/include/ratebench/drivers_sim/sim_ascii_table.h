#pragma once
// A simulated rate table's ASCII front end (drivers/ascii_table.h's dialect)
// on a TCP socket bound to 127.0.0.1 or a pseudo-terminal, over a
// TableKinematics shared with the other front ends.

#include <atomic>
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

 private:
  void serve();
  std::string answer(const std::string& line, bool* prompt);

  TableKinematics& table_;
  std::string identity_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  SimEndpoint link_;
  std::vector<double> vel_, acl_;
};

}  // namespace ratebench::sim
