#pragma once
// The local map: edge and planar features of the recent keyframes in the odometry frame,
// voxel-downsampled, each with a k-d tree (nanoflann) for nearest-neighbour search.
#include <Eigen/Geometry>
#include <deque>
#include <functional>
#include <memory>
#include <vector>

namespace gcslam::odometry {

/// Most neighbours a PointTree query returns.
constexpr int kMaxNeighbours = 16;

class PointTree {
 public:
  explicit PointTree(std::vector<Eigen::Vector3f> pts);
  ~PointTree();
  size_t size() const { return pts_.size(); }
  /// Up to k (at most kMaxNeighbours) nearest points within max_dist [m]; returns how many
  /// were found.
  int nearest(const Eigen::Vector3f& q, int k, float max_dist, std::vector<Eigen::Vector3f>* out) const;
  /// Index (into the points given) of the nearest point within max_dist [m], or -1.
  int nearestIndex(const Eigen::Vector3f& q, float max_dist) const;
  /// Indices of up to k (at most kMaxNeighbours) nearest points within max_dist [m]; returns how many.
  int nearestIndices(const Eigen::Vector3f& q, int k, float max_dist, std::vector<int>* out) const;

 private:
  struct Impl;
  std::vector<Eigen::Vector3f> pts_;
  std::unique_ptr<Impl> impl_;
};

/// One keyframe's features in the local map.
struct LocalMapFrame {
  int64_t id = 0;  ///< the keyframe's
  std::vector<Eigen::Vector3f> edges, planes;  ///< [m] odom frame
};

class LocalMap {
 public:
  /// `threads` >= 2 builds the edge and plane trees side by side.
  LocalMap(int max_keyframes, double edge_voxel, double plane_voxel, int threads = 1);
  /// Adds keyframe `id`'s features (body frame) at T_odom_body and rebuilds the trees (unless
  /// `build_trees` is false: the caller moves the points first, then calls rebuild()).
  void add(int64_t id, const Eigen::Isometry3d& T_odom_body, const std::vector<Eigen::Vector3f>& edges,
           const std::vector<Eigen::Vector3f>& planes, bool build_trees = true);
  /// The map made of these frames (newest first, as frames() gives them), as it was saved.
  void restore(std::vector<LocalMapFrame> frames);
  /// Moves the points of every frame by `fn(id, points)` (the elevation correction). The trees
  /// still hold the old points until rebuild().
  void correct(const std::function<void(int64_t id, std::vector<Eigen::Vector3f>& points)>& fn);
  /// The trees from the frames' points.
  void rebuild();
  bool empty() const { return frames_.empty(); }
  const PointTree* edges() const { return edges_.get(); }
  const PointTree* planes() const { return planes_.get(); }
  /// Newest first.
  const std::deque<LocalMapFrame>& frames() const { return frames_; }

 private:
  using Frame = LocalMapFrame;
  int max_keyframes_, threads_;
  double edge_voxel_, plane_voxel_;
  std::deque<Frame> frames_;
  std::unique_ptr<PointTree> edges_, planes_;
};

}  // namespace gcslam::odometry
