// The rawlog reader (io/rawlog.hpp) on any bytes, gzip or plain: events or DamagedInput, never a
// crash, and no allocation above the record ceiling.
#include "fuzz_input.hpp"
#include "gcslam/io/rawlog.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto p = gcslam::fuzz::writeScratch(data, size, ".rawlog");
  try {
    gcslam::io::RawlogReader r(p, 64ull << 20);
    while (r.next()) {
    }
  } catch (const gcslam::io::DamagedInput&) {
  }
  return 0;
}
