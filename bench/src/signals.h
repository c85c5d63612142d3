#pragma once
// The signals that end a process which may command motion: SIGINT (Ctrl-C),
// SIGTERM, SIGHUP (a dropped terminal or SSH session), SIGQUIT and SIGPIPE
// (a closed pipe or `tee`). The handler only records the signal: the motion
// supervisor's thread sees it within milliseconds and stops the table, and
// the command then ends through its own path (the table at rest first, then
// the report). A second signal changes nothing: it cannot skip the stop.
// With SIGPIPE caught, a write to a closed pipe fails (EPIPE) instead of
// killing the process before the table is stopped.

#include <string>

namespace ratebench::cli {

void install_stop_signals();
bool stop_requested();
std::string stop_reason();  // "SIGTERM"; empty if none

}  // namespace ratebench::cli
