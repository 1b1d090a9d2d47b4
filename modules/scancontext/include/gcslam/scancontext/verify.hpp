#pragma once
// Geometric verification of a loop candidate: the two keyframes' submaps, voxel-downsampled
// with PCL, registered point-to-plane (coarse then fine) from an initial guess; accepted only
// when it converges, the inliers fit the surfaces and the structure (not the ground) overlaps.
// Its covariance comes from the point-to-plane Hessian of the final alignment.
#include <Eigen/Geometry>

#include <string>
#include <vector>

namespace gcslam::scancontext {

struct VerifyParams {
  /// point_to_plane (ours: Gauss-Newton on a nanoflann tree), pcl_point_to_plane or pcl_gicp
  /// (PCL's IterativeClosestPointWithNormals and GeneralizedIterativeClosestPoint); the same
  /// checks follow each. docs/BENCHMARKS.md compares them.
  std::string method = "point_to_plane";
  double coarse_voxel_m = 1.0;           ///< [m] submaps for the first registration (at least 2 x the fine voxel)
  double coarse_max_distance_m = 5.0;    ///< [m] its correspondence distance (the guess's error)
  double voxel_m = 0.4;                  ///< [m] submaps for the final registration
  /// each fine submap's point budget: its voxel grows until it holds at most this many (an
  /// HDL-64E submap of 11 keyframes holds 40k points at 0.4 m; the time is about linear in them)
  int max_points = 6000;
  double max_distance_m = 1.0;           ///< [m] its correspondence distance
  int max_iterations = 30;               ///< per stage
  double inlier_radius_m = 2.0;          ///< [m] the fitness's inliers (2 m, as in the paper)
  /// [m^2] their mean squared point-to-plane distance: right loops 0.005 (streets) to 0.09
  /// (park foliage), registrations onto another place 0.15 to 0.3 (docs/BENCHMARKS.md)
  double max_fitness_m2 = 0.1;
  /// [m] a structure point (on a wall, trunk, pole, canopy: not the ground) overlaps when within
  /// max_distance_m of the other submap and this close to its surface, or within a fine voxel
  /// of one of its points
  double overlap_radius_m = 0.2;
  /// share of the newer submap's structure points that overlap: right loops 0.74 to 1.0, other
  /// places up to 0.5 (docs/BENCHMARKS.md)
  double min_overlap = 0.6;
  /// [m], [rad] floors of the loop's 1-sigma: neighbouring ICP residuals are not independent,
  /// so the Hessian alone is optimistic.
  double sigma_floor_m = 0.05, sigma_floor_rad = 0.005;
};

struct Verification {
  bool accepted = false;
  bool converged = false;
  double fitness_m2 = 0;    ///< [m^2] mean squared point-to-plane distance of the inliers (inlier_radius_m)
  double overlap = 0;       ///< share of the newer submap's structure points that overlap
  int structure_points = 0; ///< points of the newer submap on non-horizontal surfaces
  int points_from = 0, points_to = 0;  ///< after the final downsampling
  Eigen::Isometry3d T_from_to = Eigen::Isometry3d::Identity();
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity();  ///< (x y z rx ry rz), T_from_to
  double ms = 0;            ///< [ms] wall time
  std::string reason;       ///< why it was rejected
};

/// Registers `to_cloud` (the newer submap, in its keyframe's body frame) onto `from_cloud` (the
/// older, in its own) starting from `T_from_to_guess`. Translation in the from frame, rotation
/// perturbed on the right, as the graph's between factor reads the covariance.
Verification verify(const std::vector<Eigen::Vector3f>& from_cloud, const std::vector<Eigen::Vector3f>& to_cloud,
                    const Eigen::Isometry3d& T_from_to_guess, const VerifyParams& p);

/// Voxel-grid downsampling with PCL (the centroid of each occupied voxel).
std::vector<Eigen::Vector3f> voxelDownsample(const std::vector<Eigen::Vector3f>& cloud, double voxel_m);

}  // namespace gcslam::scancontext
