// Writes the LCM fixture log: one message of every type (see fixture_messages.hpp).
// Usage: gcslam-write-fixture-log OUT.lcmlog
#include <lcm/lcm-cpp.hpp>

#include <cstdio>

#include "fixture_messages.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT.lcmlog\n", argv[0]);
    return 2;
  }
  lcm::LogFile log(argv[1], "w");
  if (!log.good()) {
    std::fprintf(stderr, "cannot write %s\n", argv[1]);
    return 1;
  }
  int64_t n = 0;
  for (auto& m : gcslam::fixture::messages()) {
    lcm::LogEvent e;
    e.eventnum = n;
    e.timestamp = 1000000 + n;  // fixed, so the file is reproducible byte for byte
    e.channel = m.type;
    e.datalen = static_cast<int32_t>(m.bytes.size());
    e.data = m.bytes.data();
    if (log.writeEvent(&e) != 0) {
      std::fprintf(stderr, "write failed\n");
      return 1;
    }
    ++n;
  }
  std::printf("wrote %lld messages to %s\n", static_cast<long long>(n), argv[1]);
  return 0;
}
