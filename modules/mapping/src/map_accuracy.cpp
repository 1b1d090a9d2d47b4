#include "gcslam/mapping/map_accuracy.hpp"

#include <algorithm>
#include <cmath>

#include "gcslam/mapping/occupancy.hpp"

namespace gcslam::mapping {

DistanceSummary summarise(std::vector<double> d) {
  DistanceSummary s;
  s.count = d.size();
  if (d.empty()) return s;
  std::sort(d.begin(), d.end());
  const auto at = [&](double q) { return d[std::min(d.size() - 1, static_cast<size_t>(q * (d.size() - 1) + 0.5))]; };
  s.median_m = at(0.5);
  s.p95_m = at(0.95);
  s.max_m = d.back();
  double sum = 0;
  size_t finite = 0;
  for (double v : d) {
    if (std::isfinite(v)) {
      sum += v;
      ++finite;
    } else {
      ++s.beyond;
    }
  }
  s.mean_m = finite ? sum / finite : 0;
  return s;
}

CloudAccuracy cloudAccuracy(const std::vector<Point>& map, const SurfaceDistance& world) {
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(map.size());
  for (const Point& q : map) pts.emplace_back(q.x, q.y, q.z);
  CloudAccuracy a;
  a.distance = summarise(world(pts));
  return a;
}

OctomapAccuracy octomapAccuracy(const octomap::OcTree& tree, const SurfaceDistance& world) {
  OctomapAccuracy a;
  a.resolution_m = tree.getResolution();
  std::vector<Eigen::Vector3d> centres;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    // A pruned occupied leaf stands for all its voxels.
    forEachVoxel(it.getIndexKey(), it.getDepth(), [&](const octomap::OcTreeKey& k) {
      const octomap::point3d c = tree.keyToCoord(k);
      centres.emplace_back(c.x(), c.y(), c.z());
    });
  }
  a.occupied = centres.size();
  const std::vector<double> d = world(centres);
  size_t near = 0;
  for (double v : d) near += v <= a.resolution_m ? 1 : 0;
  a.within_one_voxel = d.empty() ? 0 : static_cast<double>(near) / d.size();
  a.distance = summarise(d);
  return a;
}

}  // namespace gcslam::mapping
