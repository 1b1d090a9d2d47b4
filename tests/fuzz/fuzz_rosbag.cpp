// ROS-bag import (io/rosbag.hpp) on any bytes, with the topics of our tests' bags.
#include "fuzz_input.hpp"
#include "gcslam/io/rosbag.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto p = gcslam::fuzz::writeScratch(data, size, ".bag");
  try {
    gcslam::io::RosbagSource src(p, {"/points", "/imu", "/fix", "/odom"}, Eigen::Isometry3d::Identity(), 64ull << 20);
    while (src.next()) {
    }
  } catch (const std::runtime_error&) {  // DamagedInput included
  }
  return 0;
}
