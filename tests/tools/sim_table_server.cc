// The simulated Modbus rate table as a process, for protocol tests with
// independent peers (mbpoll): sim_table_server PORT_FILE [SPEED]
// Serves on 127.0.0.1 (ephemeral port written to PORT_FILE) until SIGTERM
// or SIGINT.

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "ratebench/drivers_sim/sim_modbus_table.h"

int main(int argc, char** argv) {
  using namespace ratebench;
  if (argc < 2) {
    std::fprintf(stderr, "usage: sim_table_server PORT_FILE [SPEED]\n");
    return 2;
  }
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);  // before the server thread starts
  ScaledClock clock(argc > 2 ? std::atof(argv[2]) : 1.0);
  sim::TableKinematics physics(clock, 1);
  sim::SimModbusTable table(physics, {});
  if (Status s = table.start(); !s) {
    std::fprintf(stderr, "%s\n", s.error().message.c_str());
    return 3;
  }
  {
    std::ofstream f(std::string(argv[1]) + ".tmp");
    f << table.port() << "\n";
  }
  std::rename((std::string(argv[1]) + ".tmp").c_str(), argv[1]);
  int sig = 0;
  sigwait(&set, &sig);
  table.stop();
  return 0;
}
