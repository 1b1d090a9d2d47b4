// The sqlite3 reader of ROS 2 bags (io/ros2bag.hpp, ros2_sqlite.cpp) on any bytes.
#include "fuzz_input.hpp"
#include "gcslam/io/ros2bag.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto p = gcslam::fuzz::writeScratch(data, size, ".db3");
  try {
    gcslam::io::Ros2Bag bag(p, 64ull << 20);
    while (bag.next()) {
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
