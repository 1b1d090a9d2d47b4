#pragma once
// The point-cloud map: every keyframe's cloud at its map pose, voxel-downsampled with PCL's
// VoxelGrid (the centroid of each voxel, intensity averaged), optionally cleaned by PCL's
// statistical outlier removal. The map is filtered in 3D tiles whose edges lie on the voxel
// grid, so the result equals one VoxelGrid over everything (a single grid would overflow PCL's
// 32-bit voxel index on a kilometre-sized map) while the memory stays one tile's points.
#include <Eigen/Geometry>
#include <cstddef>
#include <filesystem>
#include <vector>

#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/mapping/occupancy.hpp"

namespace gcslam::mapping {

struct PointMapParams {
  double voxel_m = 0.1;        ///< leaf size of the voxel filter
  double max_range_m = 30;     ///< keyframe points farther from the sensor are left out
  double min_range_m = 0.5;    ///< and nearer ones (the vehicle)
  bool outlier_removal = false;     ///< PCL StatisticalOutlierRemoval after the voxel filter
  int outlier_neighbours = 10;      ///< its mean-k
  double outlier_std_ratio = 2.0;   ///< its standard-deviation multiplier
  Eigen::Vector3d sensor_origin_body = Eigen::Vector3d::Zero();  ///< [m] for the range limits
};

struct PointMapStats {
  size_t keyframes = 0, input_points = 0, points = 0, tiles = 0, outliers_removed = 0;
  double ms = 0;
};

/// Map points (map frame) of the keyframes in `poses` (ids the store lacks are an error).
std::vector<Point> buildPointMap(const KeyframeStore& store, const PoseMap& poses, const PointMapParams& p,
                                 PointMapStats* stats = nullptr);

enum class CloudFormat { Pcd, Ply };
/// PCD binary compressed (pcl_viewer, CloudCompare) or binary PLY, x y z intensity, atomically.
void writeCloud(const std::filesystem::path& path, const std::vector<Point>& points, CloudFormat format);
/// A PCD or PLY (by extension) with x y z (and intensity if present). Throws naming the file.
std::vector<Point> readCloud(const std::filesystem::path& path);

}  // namespace gcslam::mapping
