#include <cstdio>
#include <exception>
#include <iostream>
#include <memory>

#include "commands.h"
#include "ratebench/db/store.h"
#include "ratebench/drivers/motion_supervisor.h"

namespace ratebench::cli {

int report(const Error& error) {
  std::cerr << "ratebench: " << ratebench::db::redact_secrets(error.message) << "\n";
  return error.exit_code();
}

}  // namespace ratebench::cli

int main(int argc, char** argv) {
  using namespace ratebench::cli;
  Action action;
  const std::unique_ptr<CLI::App> app_owner = make_app(action);
  CLI::App& app = *app_owner;
  // A parse error quotes the value it refused: a store location's password never.
  app.failure_message([](const CLI::App* a, const CLI::Error& e) {
    return ratebench::db::redact_secrets(CLI::FailureMessage::simple(a, e));
  });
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
