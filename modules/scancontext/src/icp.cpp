#include "icp.hpp"

#include <nanoflann.hpp>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#include "gcslam/common/so3.hpp"

namespace gcslam::scancontext::icp {

namespace {
constexpr double kStepConverged = 1e-5;  ///< [m], [rad]
constexpr double kStepSettled = 1e-3;     ///< [m], [rad] the last step when out of iterations
constexpr double kHuberM = 0.1;          ///< [m] robust scale of a point-to-plane residual
constexpr float kPlaneRatio = 0.1f;      ///< smallest / middle eigenvalue: flatter than this is a plane
constexpr int kMinCorrespondences = 12;
}  // namespace

struct Surface::Tree {
  struct Adaptor {
    const std::vector<Eigen::Vector3f>* pts;
    size_t kdtree_get_point_count() const { return pts->size(); }
    float kdtree_get_pt(size_t i, size_t d) const { return (*pts)[i][static_cast<int>(d)]; }
    template <class BBox>
    bool kdtree_get_bbox(BBox&) const { return false; }
  };
  using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3, size_t>;
  Adaptor adaptor;
  Index index;
  explicit Tree(const std::vector<Eigen::Vector3f>* p) : adaptor{p}, index(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {}
};

Surface::Surface(std::vector<Eigen::Vector3f> points, int normal_neighbours) : points_(std::move(points)) {
  tree_ = std::make_unique<Tree>(&points_);
  normals_.assign(points_.size(), Eigen::Vector3f::Zero());
  if (points_.size() < static_cast<size_t>(normal_neighbours)) return;
  std::vector<size_t> idx(static_cast<size_t>(normal_neighbours));
  std::vector<float> d2(static_cast<size_t>(normal_neighbours));
  for (size_t i = 0; i < points_.size(); ++i) {
    const size_t n = tree_->index.knnSearch(points_[i].data(), idx.size(), idx.data(), d2.data());
    Eigen::Vector3f mean = Eigen::Vector3f::Zero();
    for (size_t j = 0; j < n; ++j) mean += points_[idx[j]];
    mean /= static_cast<float>(n);
    Eigen::Matrix3f C = Eigen::Matrix3f::Zero();
    for (size_t j = 0; j < n; ++j) {
      const Eigen::Vector3f d = points_[idx[j]] - mean;
      C += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> es(C);
    if (es.eigenvalues()[0] <= kPlaneRatio * es.eigenvalues()[1]) normals_[i] = es.eigenvectors().col(0);
  }
}

Surface::~Surface() = default;

bool Surface::nearest(const Eigen::Vector3f& q, size_t* index, float* d2) const {
  if (points_.empty()) return false;
  return tree_->index.knnSearch(q.data(), 1, index, d2) == 1;
}

Result align(const Surface& from, const std::vector<Eigen::Vector3f>& to, double max_distance, int iterations,
             Eigen::Isometry3d* T) {
  Result res;
  double last_step = std::numeric_limits<double>::infinity();
  const float max_d2 = static_cast<float>(max_distance * max_distance);
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    const Eigen::Matrix3d R = T->linear();
    int used = 0;
    for (const auto& pf : to) {
      const Eigen::Vector3d p = pf.cast<double>();
      const Eigen::Vector3d pw = *T * p;
      size_t i;
      float d2;
      if (!from.nearest(pw.cast<float>(), &i, &d2) || d2 > max_d2) continue;
      const Eigen::Vector3d n = from.normals()[i].cast<double>();
      if (n.squaredNorm() == 0) continue;
      const double r = n.dot(pw - from.points()[i].cast<double>());
      // dr/dt = n^T; R Exp(dw) p ~ R p + R (dw x p): dr/dw = n^T R [-p]x dw = (p x R^T n)^T dw.
      Eigen::Matrix<double, 6, 1> J;
      J << n, p.cross(R.transpose() * n);
      const double w = std::abs(r) <= kHuberM ? 1.0 : kHuberM / std::abs(r);
      H += w * J * J.transpose();
      g += w * J * r;
      ++used;
    }
    res.correspondences = used;
    res.iterations = it + 1;
    if (used < kMinCorrespondences) return res;
    const Eigen::Matrix<double, 6, 1> dx = -H.ldlt().solve(g);
    if (!dx.allFinite()) return res;
    last_step = std::max(dx.head<3>().norm(), dx.tail<3>().norm());
    T->translation() += dx.head<3>();
    T->linear() = R * expSO3(dx.tail<3>());
    if (dx.head<3>().norm() < kStepConverged && dx.tail<3>().norm() < kStepConverged) {
      res.converged = true;
      return res;
    }
  }
  // Out of iterations: converged only if the last step was already below a millimetre.
  res.converged = last_step < kStepSettled;
  return res;
}

}  // namespace gcslam::scancontext::icp
