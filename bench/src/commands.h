#pragma once
// Composition root: each command registers itself on the CLI11 app and says
// what to run once the arguments are parsed. Commands return the process exit
// code (docs/contracts.md: 0 ok, 1 a limit failed, 2 bad input, 3 a fault).

#include <CLI/CLI.hpp>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
// The composition root wires instruments from bench files: every command that
// connects one gets the driver factory from here.
#include "ratebench/drivers/factory.h"

namespace ratebench::sim {
struct SimLabOptions;
}

namespace ratebench::cli {

using Action = std::function<int()>;

// The whole command line (bench/src/app.cc): every command registered on one
// app, so main() and the generated reference (docs/cli.md) see the same tree.
std::unique_ptr<CLI::App> make_app(Action& action);

// Each add_* registers one command and stores what it runs in `action`.
void add_log_command(CLI::App& app, Action& action);
void add_analyze_command(CLI::App& app, Action& action);
void add_db_command(CLI::App& app, Action& action);
void add_report_command(CLI::App& app, Action& action);
void add_sim_command(CLI::App& app, Action& action);
void add_instrument_commands(CLI::App& app, Action& action);
void add_run_commands(CLI::App& app, Action& action);
// `ratebench help-reference` (hidden): writes docs/cli.md from `app`'s tree.
void add_help_reference_command(CLI::App& app, Action& action);

// The simulated lab's scenario, as both `ratebench sim` and `ratebench run
// --sim` take it (cmd_sim.cc): the site, the table's heading, the IMU's grade
// and where the lab writes its truth.
struct SimScenarioArgs {
  double heading_deg = 0.0;  // the defaults are the lab's (SimLabOptions), set when the options are added
  double latitude_deg = 0.0;
  std::string grade;
  std::string truth_out;
  std::vector<CLI::Option*> options;  // to tell whether any was given
};
void add_sim_scenario_options(CLI::App* cmd, SimScenarioArgs& a, const std::string& prefix);
bool sim_scenario_given(const SimScenarioArgs& a);
// Sets the scenario on `o`; an error for a value the lab cannot take.
Status apply_sim_scenario(const SimScenarioArgs& a, sim::SimLabOptions& o);

// --db of the commands that read a store: an existing SQLite file, or the
// lab store's postgresql:// URI or libpq string (service=NAME) (cmd_db.cc).
CLI::Validator store_location();
inline constexpr const char* kStoreHelp =
    "Store: a SQLite file, or the lab store (postgresql://host/db?sslmode=verify-full, service=NAME)";

// Prints an error the way every command does and returns its exit code.
int report(const Error& error);

const char* version();

// RB_TRY for commands: on error, report it and return its exit code.
#define RB_TRY_EXIT(var, expr)                                                \
  auto var##_result_ = (expr);                                                \
  if (!var##_result_) return ::ratebench::cli::report(var##_result_.error()); \
  auto var = std::move(*var##_result_)

}  // namespace ratebench::cli
