#include "gcslam/odometry/local_map.hpp"

#include <nanoflann.hpp>

#include "gcslam/common/parallel.hpp"

#include "gcslam/odometry/features.hpp"

namespace gcslam::odometry {

namespace {
struct CloudAdaptor {
  const std::vector<Eigen::Vector3f>* pts;
  size_t kdtree_get_point_count() const { return pts->size(); }
  float kdtree_get_pt(size_t i, size_t d) const { return (*pts)[i][static_cast<int>(d)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};
constexpr size_t kLeafSize = 10;  ///< points per k-d tree leaf (nanoflann's default)
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor>,
                                                 CloudAdaptor, 3, size_t>;
}  // namespace

struct PointTree::Impl {
  CloudAdaptor cloud;
  Tree tree;
  explicit Impl(const std::vector<Eigen::Vector3f>* p)
      : cloud{p}, tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(kLeafSize)) {
    tree.buildIndex();
  }
};

PointTree::PointTree(std::vector<Eigen::Vector3f> pts) : pts_(std::move(pts)) {
  impl_ = std::make_unique<Impl>(&pts_);
}
PointTree::~PointTree() = default;

int PointTree::nearest(const Eigen::Vector3f& q, int k, float max_dist, std::vector<Eigen::Vector3f>* out) const {
  thread_local std::vector<int> idx;
  nearestIndices(q, k, max_dist, &idx);
  out->clear();
  for (const int i : idx) out->push_back(pts_[i]);
  return static_cast<int>(out->size());
}

int PointTree::nearestIndex(const Eigen::Vector3f& q, float max_dist) const {
  if (pts_.empty()) return -1;
  size_t idx = 0;
  float d2 = 0;
  if (impl_->tree.knnSearch(q.data(), 1, &idx, &d2) < 1 || d2 > max_dist * max_dist) return -1;
  return static_cast<int>(idx);
}

int PointTree::nearestIndices(const Eigen::Vector3f& q, int k, float max_dist, std::vector<int>* out) const {
  out->clear();
  if (pts_.empty()) return 0;
  size_t idx[kMaxNeighbours];
  float d2[kMaxNeighbours];
  k = std::min(k, kMaxNeighbours);
  const size_t found = impl_->tree.knnSearch(q.data(), static_cast<size_t>(k), idx, d2);
  for (size_t i = 0; i < found; ++i)
    if (d2[i] <= max_dist * max_dist) out->push_back(static_cast<int>(idx[i]));
  return static_cast<int>(out->size());
}

LocalMap::LocalMap(int max_keyframes, double edge_voxel, double plane_voxel, int threads)
    : max_keyframes_(max_keyframes), threads_(threads), edge_voxel_(edge_voxel), plane_voxel_(plane_voxel) {}

void LocalMap::add(int64_t id, const Eigen::Isometry3d& T_odom_body, const std::vector<Eigen::Vector3f>& edges,
                   const std::vector<Eigen::Vector3f>& planes, bool build_trees) {
  Frame f;
  f.id = id;
  const Eigen::Matrix3f R = T_odom_body.linear().cast<float>();
  const Eigen::Vector3f t = T_odom_body.translation().cast<float>();
  for (const auto& p : edges) f.edges.push_back(R * p + t);
  for (const auto& p : planes) f.planes.push_back(R * p + t);
  frames_.push_front(std::move(f));
  while (static_cast<int>(frames_.size()) > max_keyframes_) frames_.pop_back();
  if (build_trees) rebuild();
}

void LocalMap::restore(std::vector<LocalMapFrame> frames) {
  frames_.assign(std::make_move_iterator(frames.begin()), std::make_move_iterator(frames.end()));
  while (static_cast<int>(frames_.size()) > max_keyframes_) frames_.pop_back();
  if (frames_.empty()) {
    edges_.reset();
    planes_.reset();
    return;
  }
  rebuild();
}

void LocalMap::correct(const std::function<void(int64_t id, std::vector<Eigen::Vector3f>& points)>& fn) {
  if (frames_.empty()) return;
  for (auto& f : frames_) {
    fn(f.id, f.edges);
    fn(f.id, f.planes);
  }
}

void LocalMap::rebuild() {
  // Newest first, so that a voxel keeps the most recent observation. The edge tree is built on
  // a second thread while this one builds the (larger) plane tree.
  auto build = [this](std::vector<Eigen::Vector3f> Frame::*member, double voxel) {
    std::vector<Eigen::Vector3f> all;
    for (const auto& fr : frames_) all.insert(all.end(), (fr.*member).begin(), (fr.*member).end());
    return std::make_unique<PointTree>(voxelDownsample(all, voxel));
  };
  runSideBySide(
      threads_, [&] { planes_ = build(&Frame::planes, plane_voxel_); },
      [&] { edges_ = build(&Frame::edges, edge_voxel_); });
}

}  // namespace gcslam::odometry
