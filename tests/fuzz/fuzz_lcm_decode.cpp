// Decoding every message type the way every node does (gcslam/lcm/node.hpp): the wire-size
// check, then lcm-gen's decode(), then the type's conversion with its content checks. The first
// byte picks the type.
#include "gcslam/lcm/convert.hpp"
#include "gcslam/lcm/wire.hpp"

namespace {

template <class Msg>
void decode(const uint8_t* data, size_t size) {
  const auto check = gcslam::lcm::wire::check<Msg>(data, static_cast<int64_t>(size));
  if (!check.ok) return;
  Msg m;
  if (m.decode(data, 0, static_cast<int>(size)) < 0) return;
  // Every type's conversion, as the nodes run it: a refusal is InvalidMessage, nothing else.
  try {
    (void)gcslam::lcm::fromLcm(m);
  } catch (const gcslam::lcm::InvalidMessage&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t* d = data + 1;
  const size_t n = size - 1;
  switch (data[0] % 14) {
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
    case 12: decode<gcslam::status2_t>(d, n); break;
    default: decode<gcslam::map_match_t>(d, n); break;
  }
  return 0;
}
