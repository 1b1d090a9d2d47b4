#pragma once
// LOAM-style features along each ring: curvature from five neighbours each side, edge points
// (sharpest) and planar points (flattest) chosen per sector, rejecting points on occlusion
// boundaries, on surfaces nearly parallel to the beam, and next to gaps of missing returns.
#include <Eigen/Core>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam::odometry {

/// Neighbours each side of a point in its curvature (LOAM), and the spacing kept around gaps,
/// occlusions and chosen edges.
constexpr int kCurvatureNeighbours = 5;

struct FeatureParams {
  int sectors = 6;                 ///< per ring
  int edges_per_sector = 20;       ///< at most
  /// [m^2] squared curvature above which a point is an edge. Range noise alone gives about
  /// (10 sigma)^2: 0.1 m^2 at sigma = 3 cm, and such "edges" lie along the rings, move with the
  /// sensor and hold the pose back (15 % of the motion lost on KITTI 0013 at 0.1).
  double edge_threshold = 1.0;
  double plane_threshold = 0.1;    ///< [m^2] below which it is planar
  double occlusion_jump_m = 0.3;   ///< range step to a neighbour that marks an occlusion edge
  bool reject_silhouettes = false; ///< also no feature on the near side of such a step
  double parallel_ratio = 0.02;    ///< range step to both neighbours, relative: beam-parallel
  double min_range_m = 1.0, max_range_m = 120.0;
};

struct Features {
  std::vector<Eigen::Vector3f> edges, planes;  ///< in the frame of the input points
};

/// Points must carry rings; within a ring they are ordered by their time. With `threads` >= 2
/// the two halves of the rings run on two threads (the same result).
Features extractFeatures(const std::vector<LidarPoint>& points, int num_rings, const FeatureParams& p,
                         int threads = 1);

/// Squared curvature of point i of a ring (exposed for tests): |sum_j (X_j - X_i)|^2 over five
/// neighbours each side (A-LOAM's form of the LOAM curvature).
double ringCurvature(const std::vector<Eigen::Vector3f>& ring, size_t i);

/// One point per voxel (the first), for clouds of features.
std::vector<Eigen::Vector3f> voxelDownsample(const std::vector<Eigen::Vector3f>& pts, double voxel);

}  // namespace gcslam::odometry
