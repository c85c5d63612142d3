#pragma once
// Composition root: each command registers itself on the CLI11 app and says
// what to run once the arguments are parsed. Commands return the process exit
// code (product.md: 0 ok, 1 a limit failed, 2 bad input, 3 a fault).

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

#include "ratebench/core/result.h"

namespace ratebench::cli {

using Action = std::function<int()>;

// Each add_* registers one command and stores what it runs in `action`.
void add_log_command(CLI::App& app, Action& action);
void add_analyze_command(CLI::App& app, Action& action);
void add_db_command(CLI::App& app, Action& action);
void add_report_command(CLI::App& app, Action& action);
void add_sim_command(CLI::App& app, Action& action);
void add_instrument_commands(CLI::App& app, Action& action);
void add_run_commands(CLI::App& app, Action& action);

// Prints an error the way every command does and returns its exit code.
int report(const Error& error);

const char* version();

// RB_TRY for commands: on error, report it and return its exit code.
#define RB_TRY_EXIT(var, expr)                                                \
  auto var##_result_ = (expr);                                                \
  if (!var##_result_) return ::ratebench::cli::report(var##_result_.error()); \
  auto var = std::move(*var##_result_)

}  // namespace ratebench::cli
