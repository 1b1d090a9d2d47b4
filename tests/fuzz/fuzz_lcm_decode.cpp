// Decoding every message type the way every node does (common/node.hpp): the wire-size check,
// then lcm-gen's decode(), then our conversion for the sensor types. The first byte picks the
// type.
#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/lcm_wire.hpp"
#include "gcslam/gps_fix_t.hpp"
#include "gcslam/gravity_t.hpp"
#include "gcslam/imu_t.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/loop_t.hpp"
#include "gcslam/octomap_t.hpp"
#include "gcslam/odometry_t.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/pose_t.hpp"
#include "gcslam/status2_t.hpp"
#include "gcslam/status_t.hpp"
#include "gcslam/wheel_odom_t.hpp"

namespace {

template <class Msg>
void decode(const uint8_t* data, size_t size) {
  const auto check = gcslam::lcmwire::check<Msg>(data, static_cast<int64_t>(size));
  if (!check.ok) return;
  Msg m;
  if (m.decode(data, 0, static_cast<int>(size)) < 0) return;
  if constexpr (std::is_same_v<Msg, gcslam::lidar_scan_t> || std::is_same_v<Msg, gcslam::imu_t> ||
                std::is_same_v<Msg, gcslam::wheel_odom_t> || std::is_same_v<Msg, gcslam::gps_fix_t> ||
                std::is_same_v<Msg, gcslam::odometry_t> || std::is_same_v<Msg, gcslam::pose_t>) {
    try {
      (void)gcslam::fromLcm(m);
    } catch (const std::invalid_argument&) {
    }
  } else if constexpr (std::is_same_v<Msg, gcslam::path_t>) {
    try {
      (void)gcslam::keyframePoses(m);
    } catch (const std::invalid_argument&) {
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t* d = data + 1;
  const size_t n = size - 1;
  switch (data[0] % 13) {
    case 0: decode<gcslam::lidar_scan_t>(d, n); break;
    case 1: decode<gcslam::imu_t>(d, n); break;
    case 2: decode<gcslam::wheel_odom_t>(d, n); break;
    case 3: decode<gcslam::gps_fix_t>(d, n); break;
    case 4: decode<gcslam::odometry_t>(d, n); break;
    case 5: decode<gcslam::keyframe_t>(d, n); break;
    case 6: decode<gcslam::gravity_t>(d, n); break;
    case 7: decode<gcslam::loop_t>(d, n); break;
    case 8: decode<gcslam::path_t>(d, n); break;
    case 9: decode<gcslam::pose_t>(d, n); break;
    case 10: decode<gcslam::octomap_t>(d, n); break;
    case 11: decode<gcslam::status_t>(d, n); break;
    default: decode<gcslam::status2_t>(d, n); break;
  }
  return 0;
}
