// Our bounded LCM log reader (common/lcm_log.hpp) on any bytes: every event it returns lies
// inside the file and within the maximum.
#include <cstdlib>
#include <filesystem>

#include "fuzz_input.hpp"
#include "gcslam/common/lcm_log.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto p = gcslam::fuzz::writeScratch(data, size, ".lcmlog");
  constexpr uint64_t kMax = 1 << 16;
  gcslam::LcmLogReader r(p, kMax);
  uint64_t bytes = 0;
  while (auto e = r.next()) {
    if (e->data.size() > kMax || e->offset >= size || e->channel.empty()) std::abort();
    bytes += e->data.size() + e->channel.size();
  }
  if (bytes > size) std::abort();
  return 0;
}
