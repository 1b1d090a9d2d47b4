// The CDR decoders of the ROS 2 messages GC-SLAM reads (io/ros2_messages.hpp) on any bytes: the
// first byte picks the message type, the rest is the message.
#include <cstdint>
#include <stdexcept>
#include <string_view>

#include "gcslam/io/ros2_messages.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string_view msg(reinterpret_cast<const char*>(data + 1), size - 1);
  namespace r2 = gcslam::io::ros2;
  gcslam::io::CloudCounts counts;
  try {
    switch (data[0] % 6) {
      case 0: r2::decodePointCloud2(msg, Eigen::Isometry3d::Identity(), &counts); break;
      case 1: r2::decodeLivoxCustomMsg(msg, Eigen::Isometry3d::Identity(), &counts); break;
      case 2: r2::decodeImu(msg); break;
      case 3: r2::decodeNavSatFix(msg); break;
      case 4: r2::decodeOdometry(msg); break;
      default: r2::decodeString(msg); break;
    }
  } catch (const std::runtime_error&) {  // cdr::Error included
  }
  return 0;
}
