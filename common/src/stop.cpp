#include "gcslam/common/stop.hpp"

#include <cstdio>
#include <cstring>

namespace gcslam::stop {

namespace {

volatile std::sig_atomic_t g_signal = 0;

/// The first SIGINT or SIGTERM: noted, and both back to their default action, so that the next
/// one, whichever, ends the process (sigaction is async-signal-safe).
void onSignal(int sig) {
  g_signal = sig;
  struct sigaction dfl;
  std::memset(&dfl, 0, sizeof dfl);
  dfl.sa_handler = SIG_DFL;
  sigemptyset(&dfl.sa_mask);
  sigaction(SIGINT, &dfl, nullptr);
  sigaction(SIGTERM, &dfl, nullptr);
}

}  // namespace

void onSignals() {
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = onSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool requested() { return g_signal != 0; }

int signalNumber() { return g_signal; }

const char* signalName(int sig) {
  switch (sig) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    default: {
      static thread_local char name[24];
      std::snprintf(name, sizeof name, "signal %d", sig);
      return name;
    }
  }
}

}  // namespace gcslam::stop
