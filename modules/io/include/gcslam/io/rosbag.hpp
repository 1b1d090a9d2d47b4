#pragma once
// ROS1 bags, read with Debian's librosbag-storage (no ROS install, no roscore).
//
// - sensor_msgs/PointCloud2: x y z, intensity, ring, and the per-point time field of the common
//   drivers: `time` (Velodyne, float32 s after the stamp), `t` (Ouster, uint32 ns),
//   `timestamp` (Hesai, float64 absolute s; relative if small), `offset_time` (Livox, uint32
//   ns). Integer time fields are nanoseconds, float ones seconds; a float above 1e6 is absolute.
//   The sweep starts at its earliest point; points at the origin or non-finite are dropped.
// - sensor_msgs/Imu: angular_velocity, linear_acceleration (REP 145: specific force, +g up at
//   rest), orientation unless orientation_covariance[0] == -1.
// - sensor_msgs/NavSatFix: position_covariance is ENU; status NO_FIX -> none, FIX -> single,
//   SBAS/GBAS -> dgps, and a GBAS fix with sigma below 5 cm -> fixed, below 0.5 m -> float
//   (NavSatFix cannot say RTK).
// - nav_msgs/Odometry: twist in the child (body) frame as wheel odometry.
// Events come out in timestamp order (a one-second reorder window absorbs the gap between a
// message's header stamp and the time the bag recorded it).
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"
#include "gcslam/io/event_source.hpp"
#include "gcslam/io/reorder.hpp"

namespace gcslam::io {

/// A topic of a bag (either ROS version) with its message type and count.
struct BagTopic {
  std::string name, type;
  std::string serialization = "cdr";  ///< ROS 2; ROS 1 bags are "ros1"
  int64_t messages = -1;              ///< -1: unknown until read
};

/// The topics of a ROS 1 bag, from its index (rosbag's connections). Throws naming the bag.
std::vector<BagTopic> listRos1Bag(const std::filesystem::path& bag, uint64_t max_record_bytes = 512ull << 20);

struct RosbagTopics {
  std::string lidar;  ///< required
  std::string imu;    ///< required
  std::string gps;    ///< optional, empty = none
  std::string odom;   ///< optional, empty = none
};

class RosbagSource : public EventSource {
 public:
  /// Throws std::runtime_error if the bag cannot be opened or a named topic is absent or of the
  /// wrong type. `T_body_lidar` is stored in every scan (bags rarely carry it outside /tf).
  /// A message whose size fields ask for more than `max_record_bytes` is damage (DamagedInput:
  /// the import ends there, keeping what came before), never an allocation.
  RosbagSource(const std::filesystem::path& bag, const RosbagTopics& topics,
               const Eigen::Isometry3d& T_body_lidar = Eigen::Isometry3d::Identity(),
               uint64_t max_record_bytes = 512ull << 20);
  ~RosbagSource() override;
  std::optional<SensorEvent> next() override;
  double progress() const override;
  int64_t totalScans() const override { return total_scans_; }
  std::string describe() const override;
  int64_t droppedPoints() const { return dropped_points_; }
  int64_t scansWithoutTime() const { return scans_without_time_; }

 private:
  bool readOne();  ///< converts one bag message into window_; false at the end
  struct Impl;
  std::unique_ptr<Impl> impl_;
  ReorderWindow window_;
  int64_t total_scans_ = -1, dropped_points_ = 0, scans_without_time_ = 0, messages_ = 0;
  uint64_t max_record_bytes_;
  std::optional<DamagedInput> pending_damage_;
  bool done_ = false;
};

}  // namespace gcslam::io
