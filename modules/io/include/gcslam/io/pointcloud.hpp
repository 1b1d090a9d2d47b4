#pragma once
// A LiDAR sweep from the PointCloud2 layout both ROS versions share (fields by name, offset and
// datatype inside each point_step-byte point), and the conversions of the other sensor
// messages whose meaning ROS 1 and ROS 2 share: what the ROS 1 and ROS 2 readers have in common.
//
// - x y z, intensity (or reflectivity), ring (or laser_id, channel), and the per-point time
//   field of the common drivers: `time` (Velodyne, float32 s after the stamp), `t` (Ouster,
//   uint32 ns), `timestamp` (Hesai, float64 absolute s; relative if small), `offset_time`
//   (Livox, uint32 ns). Integer time fields are nanoseconds, float ones seconds; a float above
//   1e6 is absolute. The sweep starts at its earliest point; points at the origin or non-finite
//   are dropped.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam::io {

struct CloudField {
  std::string name;
  uint32_t offset = 0;
  uint8_t datatype = 0;  ///< sensor_msgs/PointField: 1 INT8 .. 8 FLOAT64
  uint32_t count = 1;
};

/// A PointCloud2 message's content, its data borrowed.
struct CloudView {
  int64_t stamp_utime = 0;
  std::string frame_id;
  uint32_t height = 0, width = 0, point_step = 0;
  bool big_endian = false;
  std::vector<CloudField> fields;
  const uint8_t* data = nullptr;
  size_t size = 0;
};

struct CloudCounts {
  int64_t dropped_points = 0;
  bool had_time = true;
};

/// The sweep. Throws std::runtime_error for data shorter than width x height x point_step,
/// missing x/y/z, or a field that does not fit in point_step (naming it).
LidarScan scanFromCloud(const CloudView& pc, const Eigen::Isometry3d& T_body_lidar, CloudCounts* counts);

/// sensor_msgs/NavSatStatus (position_covariance ENU): NO_FIX -> none, FIX -> single, SBAS ->
/// dgps, GBAS with sigma below 5 cm -> fixed, below 0.5 m -> float, else dgps (NavSatFix cannot
/// say RTK).
FixType navSatFixType(int status, const Eigen::Matrix3d& cov_enu);

/// REP 145's orientation: none when orientation_covariance[0] == -1 or the quaternion is not
/// near unit length.
std::optional<Eigen::Quaterniond> imuOrientation(double w, double x, double y, double z, double covariance0);

}  // namespace gcslam::io
