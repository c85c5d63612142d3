#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.h"

namespace ratebench::cli {

int report(const Error& error) {
  std::cerr << "ratebench: " << error.message << "\n";
  return error.exit_code();
}

}  // namespace ratebench::cli

int main(int argc, char** argv) {
  using namespace ratebench::cli;
  Action action;
  const std::unique_ptr<CLI::App> app_owner = make_app(action);
  CLI::App& app = *app_owner;
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    // CLI11 answers --help and --version through exceptions with code 0.
    return rc == 0 ? 0 : 2;
  }
  return action ? action() : 2;
}
