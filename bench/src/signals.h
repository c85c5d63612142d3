#pragma once
// Ctrl-C and SIGTERM for long commands: the first one asks the command to
// stop (and it brings the table to a controlled stop); the handler only sets
// a flag, so every stop goes through the command's own abort path.

namespace ratebench::cli {

void install_stop_signals();
bool stop_requested();
int stop_signal();  // the signal that asked, 0 if none

}  // namespace ratebench::cli
