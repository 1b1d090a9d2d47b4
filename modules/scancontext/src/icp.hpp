#pragma once
// Point-to-plane ICP by Gauss-Newton on a nanoflann k-d tree (the verification's registration;
// PCL's GICP and point-to-plane ICP took 4 to 10 times longer on the same submaps, see
// docs/BENCHMARKS.md), and the surface normals it and the checks after it use.
#include <Eigen/Geometry>

#include <memory>
#include <vector>

namespace gcslam::scancontext::icp {

/// A cloud with a k-d tree and a unit normal per point (zero where the neighbourhood is no plane).
class Surface {
 public:
  explicit Surface(std::vector<Eigen::Vector3f> points, int normal_neighbours = 10);
  ~Surface();
  const std::vector<Eigen::Vector3f>& points() const { return points_; }
  const std::vector<Eigen::Vector3f>& normals() const { return normals_; }
  /// Index of the nearest point and its squared distance; false if the cloud is empty.
  bool nearest(const Eigen::Vector3f& q, size_t* index, float* d2) const;

 private:
  struct Tree;
  std::vector<Eigen::Vector3f> points_, normals_;
  std::unique_ptr<Tree> tree_;
};

struct Result {
  bool converged = false;
  int iterations = 0;
  int correspondences = 0;  ///< in the last iteration
};

/// Aligns `to` onto `from`: T (in/out) maps `to` points into `from`'s frame. Correspondences are
/// nearest neighbours within `max_distance` with a plane normal; r = n^T (R p + t - q),
/// perturbed as t + dt, R Exp(dw); a Huber weight at `huber_m`. Converged when the step is
/// below 1e-5 m and rad.
Result align(const Surface& from, const std::vector<Eigen::Vector3f>& to, double max_distance, int iterations,
             Eigen::Isometry3d* T);

}  // namespace gcslam::scancontext::icp
