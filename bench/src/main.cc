#include <cstdio>
#include <exception>
#include <iostream>

#include "commands.h"
#include "ratebench/drivers/motion_supervisor.h"

namespace ratebench::cli {

int report(const Error& error) {
  std::cerr << "ratebench: " << error.message << "\n";
  return error.exit_code();
}

}  // namespace ratebench::cli

int main(int argc, char** argv) {
  using namespace ratebench::cli;
  CLI::App app{
      "ratebench: controller for IMU calibration and test benches.\n"
      "Runs scripted procedures on a rate table, a digital level and the IMU under test,\n"
      "fits sensor errors and keeps every turn-on trial. Exit codes: 0 ok, 1 a limit\n"
      "failed, 2 bad input or usage, 3 an instrument or I/O fault."};
  app.set_version_flag("--version", std::string("ratebench ") + version());
  app.require_subcommand(1);
  Action action;
  add_analyze_command(app, action);
  add_db_command(app, action);
  add_log_command(app, action);
  add_report_command(app, action);
  add_sim_command(app, action);
  add_instrument_commands(app, action);
  add_run_commands(app, action);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    // CLI11 answers --help and --version through exceptions with code 0.
    return rc == 0 ? 0 : 2;
  }
  // A table must not keep turning because of a bug: an exception unwinds
  // through the motion supervisor (which stops the table) to here, and
  // std::terminate sends a stop to every axis before the process dies.
  std::set_terminate([] {
    ratebench::drivers::MotionSupervisor::emergency_stop_all();
    std::abort();
  });
  try {
    return action ? action() : 2;
  } catch (const std::exception& e) {
    return report(ratebench::Error::fault(std::string("internal error: ") + e.what()));
  } catch (...) {
    return report(ratebench::Error::fault("internal error: an unknown exception"));
  }
}
