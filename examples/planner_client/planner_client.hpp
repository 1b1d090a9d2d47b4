#pragma once
// What a planner does with GCSLAM_OCTOMAP: each message is the whole map (frame "map",
// gravity-aligned, z up); deserialise it with OctoMap, replace the previous map, and ask "is this
// point free, occupied or unknown" and "is this straight path free". Unknown is not free.
#include <octomap/OcTree.h>

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "gcslam/common/messages.hpp"

namespace gcslam::planner {

enum class Cell { Free, Occupied, Unknown };
const char* name(Cell c);

struct PathAnswer {
  bool free = false;              ///< every voxel on the segment is known free
  Cell blocked_by = Cell::Free;   ///< Occupied or Unknown when not free
  Eigen::Vector3d where = Eigen::Vector3d::Zero();  ///< [m] centre of the first such voxel
};

class MapView {
 public:
  /// Decodes a received GCSLAM_OCTOMAP (raw LCM bytes, sizes checked before decoding, then the
  /// stack's conversion, gcslam/lcm/convert.hpp). Throws std::runtime_error saying what is wrong.
  static MapView fromLcm(const void* data, int64_t size);
  /// From an already converted message.
  static MapView fromMessage(const OctomapBinary& m);

  Cell at(const Eigen::Vector3d& p_map) const;
  /// Walks every voxel the segment a -> b crosses (both ends included).
  PathAnswer path(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;

  int64_t utime() const { return utime_; }
  double resolution() const { return tree_->getResolution(); }
  size_t leaves() const { return tree_->getNumLeafNodes(); }
  const octomap::OcTree& tree() const { return *tree_; }

 private:
  std::shared_ptr<octomap::OcTree> tree_;
  int64_t utime_ = 0;
};

}  // namespace gcslam::planner
