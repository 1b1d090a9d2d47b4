#pragma once
// Raising LiDAR points in elevation about the sensor's origin, the range and azimuth kept: a
// beam-calibration correction (KITTI's HDL-64E needs 0.205 deg; the odometry's self-calibration
// applies its own estimate).
#include <Eigen/Core>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam {

/// Raises every point by `angle_rad` in elevation (rotation about p x up, by Rodrigues).
void raiseElevation(std::vector<LidarPoint>& points, double angle_rad);
void raiseElevation(std::vector<Eigen::Vector3f>& points, double angle_rad);

}  // namespace gcslam
