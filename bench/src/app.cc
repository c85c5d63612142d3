#include <memory>

#include "commands.h"

namespace ratebench::cli {

std::unique_ptr<CLI::App> make_app(Action& action) {
  auto app = std::make_unique<CLI::App>(
      "ratebench: controller for IMU calibration and test benches.\n"
      "Runs scripted procedures on a rate table, a digital level and the IMU under test,\n"
      "fits sensor errors and keeps every turn-on trial. Exit codes: 0 ok, 1 a limit\n"
      "failed, 2 bad input or usage, 3 an instrument or I/O fault.");
  app->set_version_flag("--version", std::string("ratebench ") + version());
  app->require_subcommand(1);
  // Every option shows its default (in --help and docs/cli.md); subcommands inherit this.
  app->option_defaults()->always_capture_default();
  add_analyze_command(*app, action);
  add_db_command(*app, action);
  add_log_command(*app, action);
  add_report_command(*app, action);
  add_sim_command(*app, action);
  add_instrument_commands(*app, action);
  add_run_commands(*app, action);
  add_help_reference_command(*app, action);
  return app;
}

}  // namespace ratebench::cli
