#pragma once
// The one place where LCM messages and the plain structs of gcslam/common/types.hpp meet.
#include "gcslam/common/types.hpp"
#include "gcslam/gps_fix_t.hpp"
#include "gcslam/imu_t.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/odometry_t.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/pose_t.hpp"
#include "gcslam/wheel_odom_t.hpp"

namespace gcslam {

gcslam::lidar_scan_t toLcm(const LidarScan& s);
gcslam::imu_t toLcm(const ImuSample& s);
gcslam::wheel_odom_t toLcm(const WheelOdom& w);
gcslam::gps_fix_t toLcm(const GpsFix& f);

/// The fromLcm() functions throw std::invalid_argument when array sizes disagree with the
/// declared counts or an enum is out of range.
LidarScan fromLcm(const gcslam::lidar_scan_t& m);
ImuSample fromLcm(const gcslam::imu_t& m);
WheelOdom fromLcm(const gcslam::wheel_odom_t& m);
GpsFix fromLcm(const gcslam::gps_fix_t& m);

StampedPose fromLcm(const gcslam::odometry_t& m);
StampedPose fromLcm(const gcslam::pose_t& m);
/// A GCSLAM_PATH's (keyframe id, T_map_body) pairs; throws std::invalid_argument naming the
/// path's time and the keyframe whose pose is not finite.
std::vector<std::pair<int64_t, Eigen::Isometry3d>> keyframePoses(const gcslam::path_t& m);

}  // namespace gcslam
