#pragma once
// How close a map lies to the true world: the distance of every map point to the nearest true
// surface (point-cloud map), and the share of occupied voxels whose centre lies within one voxel
// edge of a true surface (OctoMap). The world answers distances through `SurfaceDistance` (the
// simulator's, in gcslam eval-map), so this core needs no simulator.
#include <octomap/OcTree.h>

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "gcslam/mapping/keyframe_store.hpp"

namespace gcslam::mapping {

/// [m] distance of each point to the nearest true surface (+infinity: none near).
using SurfaceDistance = std::function<std::vector<double>(const std::vector<Eigen::Vector3d>&)>;

struct DistanceSummary {
  size_t count = 0;
  double median_m = 0, p95_m = 0, max_m = 0, mean_m = 0;
  size_t beyond = 0;  ///< points with no surface within the query radius (counted as +inf)
};

struct CloudAccuracy {
  DistanceSummary distance;
};

struct OctomapAccuracy {
  size_t occupied = 0;               ///< occupied leaves (at the finest level)
  double within_one_voxel = 0;       ///< fraction whose centre is within one voxel edge of a surface
  DistanceSummary distance;          ///< of the occupied voxels' centres
  double resolution_m = 0;
};

DistanceSummary summarise(std::vector<double> d);
CloudAccuracy cloudAccuracy(const std::vector<Point>& map, const SurfaceDistance& world);
OctomapAccuracy octomapAccuracy(const octomap::OcTree& tree, const SurfaceDistance& world);

}  // namespace gcslam::mapping
