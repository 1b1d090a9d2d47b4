// The MCAP reader of ROS 2 bags (io/ros2bag.hpp, ros2_mcap.cpp) on any bytes: every message it
// returns is decoded as each sensor message too.
#include "fuzz_input.hpp"
#include "gcslam/io/ros2_messages.hpp"
#include "gcslam/io/ros2bag.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto p = gcslam::fuzz::writeScratch(data, size, ".mcap");
  try {
    gcslam::io::Ros2Bag bag(p, 64ull << 20);
    while (const auto m = bag.next()) {
      gcslam::io::CloudCounts counts;
      try {
        gcslam::io::ros2::decodePointCloud2(m->data, Eigen::Isometry3d::Identity(), &counts);
      } catch (const std::runtime_error&) {
      }
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
