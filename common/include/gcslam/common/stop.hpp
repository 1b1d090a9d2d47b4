#pragma once
// SIGINT and SIGTERM as a request to stop, for a program that saves what it holds before it
// exits (gcslam run, a module's process, a driver): the first signal only sets a flag the
// program's loop looks at; a second one ends the process at once (the signal's default action),
// for a user who does not want to wait for the save.
#include <csignal>

namespace gcslam::stop {

/// Installs the handlers (idempotent). Until then requested() is false.
void onSignals();
/// A stop was asked for.
bool requested();
/// The signal that asked (SIGINT, SIGTERM), 0 if none.
int signalNumber();
/// "SIGINT", "SIGTERM" or "signal N".
const char* signalName(int sig);

}  // namespace gcslam::stop
