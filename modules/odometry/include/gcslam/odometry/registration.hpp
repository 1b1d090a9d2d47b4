#pragma once
// Scan-to-map matching: point-to-line residuals for edge features and point-to-plane residuals
// for planar features against the local map, solved with Ceres under a Huber loss, with the
// correspondences searched again a few times. Degeneracy: eigenvalues of the 6x6 Gauss-Newton
// Hessian (body-frame tangent); along eigenvectors below the threshold the prediction is kept
// (Zhang, Kaess, Singh, "On degeneracy of optimization-based state estimation problems",
// ICRA 2016).
#include <Eigen/Geometry>

#include "gcslam/odometry/features.hpp"
#include "gcslam/odometry/local_map.hpp"

namespace gcslam::odometry {

struct RegistrationParams {
  int outer_iterations = 4;         ///< correspondence searches
  int solver_iterations = 5;        ///< Ceres iterations per search
  double max_corr_dist_m = 1.0;     ///< [m] neighbours farther than this are ignored
  double huber_m = 0.1;             ///< [m] robust loss scale
  double degeneracy_eigen = 3.0;    ///< [1/m^2] Hessian eigenvalue below which a direction is degenerate (30 froze open park areas)
  double residual_sigma_m = 0.05;   ///< [m] assumed residual noise, for the covariance
  int neighbours = 5;               ///< map points whose PCA makes a feature's line or plane
  double line_ratio = 10.0;         ///< a map line: largest eigenvalue / second of its neighbours
  double plane_ratio = 0.05;        ///< a map plane: smallest eigenvalue / second
  double plane_max_offset_m = 0.2;  ///< [m] every neighbour of a map plane within this of it
  int min_correspondences = 20;     ///< fewer (lines + planes) in a search: no solve, stop
  int threads = 2;                  ///< correspondence search (odometry.threads); Ceres runs on one
};

struct RegistrationResult {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();  ///< T_odom_body
  int edges_used = 0, planes_used = 0;
  bool degenerate = false;
  Eigen::Matrix<double, 6, 1> eigenvalues = Eigen::Matrix<double, 6, 1>::Zero();  ///< of the Hessian, ascending
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity();  ///< (x y z rx ry rz), body
  double rms_residual_m = 0;
  double search_ms = 0, solve_ms = 0;  ///< [ms] correspondence search and Ceres, all passes
};

/// R(q) p for a unit quaternion q = (x y z w) (Ceres' EigenQuaternionManifold order) and, if J is
/// given, its Jacobian with respect to those four coordinates (for the analytic residuals).
Eigen::Vector3d rotateWithJacobian(const double* q, const Eigen::Vector3d& p, Eigen::Matrix<double, 3, 4>* J);

RegistrationResult registerScan(const Features& body, const LocalMap& map, const Eigen::Isometry3d& T_init,
                                const RegistrationParams& prm);

}  // namespace gcslam::odometry
