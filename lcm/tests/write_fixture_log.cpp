// Writes an LCM fixture log: one message of every type added in a release (see
// fixture_messages.hpp). Usage: gcslam-write-fixture-log OUT.lcmlog [RELEASE] (default 1).
#include <lcm/lcm-cpp.hpp>

#include <cstdio>
#include <cstdlib>

#include "fixture_messages.hpp"

int main(int argc, char** argv) {
  if (argc != 2 && argc != 3) {
    std::fprintf(stderr, "usage: %s OUT.lcmlog [RELEASE 1..%d]\n", argv[0], gcslam::fixture::kLatestRelease);
    return 2;
  }
  const int release = argc == 3 ? std::atoi(argv[2]) : 1;
  if (release < 1 || release > gcslam::fixture::kLatestRelease) {
    std::fprintf(stderr, "release must be 1..%d\n", gcslam::fixture::kLatestRelease);
    return 2;
  }
  ::lcm::LogFile log(argv[1], "w");
  if (!log.good()) {
    std::fprintf(stderr, "cannot write %s\n", argv[1]);
    return 1;
  }
  int64_t n = 0;
  for (auto& m : gcslam::fixture::messagesAddedIn(release)) {
    ::lcm::LogEvent e;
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
