#pragma once
// The ROS 2 messages GC-SLAM reads, decoded from CDR (cdr.hpp) field by field in the order of
// their ROS 2 definitions (rosidl; the layouts in the comments of ros2_messages.cpp), converted
// as the ROS 1 importer converts them (pointcloud.hpp). Each throws cdr::Error naming the byte
// and the field when the message does not decode, and std::runtime_error when it decodes but
// cannot be used (a cloud without x, y, z).
#include <Eigen/Geometry>

#include <string>
#include <string_view>

#include "gcslam/common/types.hpp"
#include "gcslam/io/pointcloud.hpp"

namespace gcslam::io::ros2 {

constexpr const char* kPointCloud2 = "sensor_msgs/msg/PointCloud2";
constexpr const char* kLivoxCustomMsg = "livox_ros_driver2/msg/CustomMsg";
constexpr const char* kImu = "sensor_msgs/msg/Imu";
constexpr const char* kNavSatFix = "sensor_msgs/msg/NavSatFix";
constexpr const char* kOdometry = "nav_msgs/msg/Odometry";
constexpr const char* kString = "std_msgs/msg/String";

LidarScan decodePointCloud2(std::string_view cdr, const Eigen::Isometry3d& T_body_lidar, CloudCounts* counts);
/// Livox's own sweep: a time base [ns] and per point an offset time [ns], x y z, reflectivity,
/// tag and line (the ring).
LidarScan decodeLivoxCustomMsg(std::string_view cdr, const Eigen::Isometry3d& T_body_lidar, CloudCounts* counts);
ImuSample decodeImu(std::string_view cdr);
GpsFix decodeNavSatFix(std::string_view cdr);
/// The twist in the child (body) frame, as wheel odometry.
WheelOdom decodeOdometry(std::string_view cdr);
std::string decodeString(std::string_view cdr);

}  // namespace gcslam::io::ros2
