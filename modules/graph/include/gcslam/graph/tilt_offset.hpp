#pragma once
// The tilt-offset rule (decision 42): the block (dx, dy) between the measured up and the body is
// held at its prior's mean until the data alone fix it to `tilt_offset_observed_sigma_rad` (turns
// make it observable); from then on it is estimated. On a straight road a free block would only
// follow the noise (a few mrad: metres per km).
#include <Eigen/Core>
#include <limits>
#include <string>

#include "gcslam/graph/params.hpp"
#include "gcslam/graph/solve.hpp"

namespace gcslam::graph {

/// The tilt offset's estimate: d = (dx, dy) [rad] of R_off = Exp(dx, dy, 0), and 1-sigma.
struct TiltOffset {
  Eigen::Vector2d d = Eigen::Vector2d::Zero();
  Eigen::Vector2d sigma = Eigen::Vector2d::Zero();
  bool sigma_known = false;  ///< computed at the last global solve
  /// The data alone fix it to `tilt_offset_observed_sigma_rad` (turns): the block is free. Until
  /// then it is held at its prior's mean and `sigma` is about the prior's.
  bool observed = false;
  double data_sigma = std::numeric_limits<double>::infinity();  ///< [rad] the data's own, worst direction
};

/// When the tilt block is estimated: its prior's sigma and how well the data must fix it.
struct TiltRule {
  bool estimate = false;  ///< gravity and tilt_offset both on
  double prior_sigma_rad = 0, observed_sigma_rad = 0;
  static TiltRule fromParams(const Params& p);
};

/// Solves `problem` (which holds the tilt `block` if any factor uses it) with the block held at its
/// value until the data observe it; the solve that first observes it is repeated with the block
/// free. `tilt` carries the block's state (its estimate, sigma, and whether it is observed).
SolveOutcome solveWithTilt(ceres::Problem& problem, double* block, const TiltRule& rule, TiltOffset& tilt,
                           int iterations, Tolerance tolerance);

/// The note of the update in which the tilt block is first observed.
std::string tiltObservedNote(const TiltOffset& t);

}  // namespace gcslam::graph
