#include <cctype>
#include <cstdio>
#include <exception>
#include <iostream>
#include <memory>
#include <string>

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
  // A parse error quotes the value it refused: a store location's password
  // never. A password with a space the shell split is two arguments, the
  // second not recognisable as a password: a command line that holds one
  // anywhere is not repeated at all.
  bool holds_secret = false;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    for (char& c : arg) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    holds_secret = holds_secret || arg.find("password") != std::string::npos ||
                   arg.find("pass%") != std::string::npos || ratebench::db::redact_secrets(argv[i]) != argv[i];
    // scheme://user:SECRET with the rest split off: what follows the colon is not a port.
    if (const size_t at = arg.find("://"); at != std::string::npos) {
      const std::string authority = arg.substr(at + 3, arg.find('/', at + 3) - (at + 3));
      const size_t colon = authority.find(':');
      holds_secret = holds_secret || (colon != std::string::npos &&
                                      authority.find_first_not_of("0123456789", colon + 1) != std::string::npos);
    }
  }
  app.failure_message([holds_secret](const CLI::App* a, const CLI::Error& e) {
    if (holds_secret)
      return std::string("the command line of ") + a->get_name() +
             " could not be parsed (not repeated here: it holds a password); see --help\n";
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
