#pragma once
// The graph module's parameters (config section `graph`, modules/graph/README.md).
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"

namespace gcslam::graph {

struct Params {
  std::string mode = "incremental";  ///< incremental or batch
  bool gravity = true, tilt_offset = true, gps = true, loops = true;
  // Odometry between factors: the keyframe's relative covariance, each sigma floored at
  // floor + per_m x the distance between the keyframes.
  double odometry_sigma_floor_m = 0.005, odometry_sigma_per_m = 0.002;        ///< [m], [m/m]
  double odometry_sigma_floor_rad = 2e-4, odometry_sigma_rad_per_m = 1e-4;    ///< [rad], [rad/m]
  // The gauge: the first keyframe's position and yaw; its tilt weakly with gravity (the
  // gravity factors level the graph), strongly without.
  double prior_sigma_m = 1e-3, prior_sigma_yaw_rad = 1e-3;      ///< [m], [rad]
  double prior_sigma_tilt_rad = 0.1, prior_sigma_tilt_rad_without_gravity = 1e-3;  ///< [rad]
  double tilt_offset_prior_deg = 1.0;   ///< [deg] 1-sigma prior of the tilt-offset block
  /// [rad] the prior's mean (dx, dy): a calibration tilt known from an earlier run with turns
  /// (its status reports it), carried to a route that cannot observe it.
  std::vector<double> tilt_offset_prior_rad = {0, 0};
  /// [rad] the block is held at its prior's mean until the data alone fix it this well (its
  /// worst direction, at a global solve); then it is free for the rest of the run. On a
  /// straight road a free block would only follow the noise (a few mrad: metres per km).
  double tilt_offset_observed_sigma_rad = 2e-3;
  // Incremental tier.
  int window_keyframes = 20;            ///< newest keyframes always in the local problem
  double moved_threshold_m = 0.01;      ///< [m] a keyframe moved more stays active next time
  double moved_threshold_rad = 1e-3;    ///< [rad]
  int local_iterations = 5;
  int global_every_keyframes = 100;     ///< a global solve at least this often
  int global_iterations = 100;
  /// With Execution::Inline (gcslam run), a global solve is applied exactly this many keyframes
  /// after it started; with Execution::Background as soon as it is done.
  int global_apply_after_keyframes = 10;
  // GPS.
  std::vector<double> gps_lever_arm = {0, 0, 0};  ///< [m] antenna in the body frame
  double gps_init_spread_m = 20.0;      ///< [m] route spread before the map-to-ENU yaw is fitted
  double gps_sigma_floor_m = 0.01;      ///< [m] no fix is more certain than this per axis
  double gps_gate_chi2 = 16.27;         ///< 99.9 % of chi-square, 3 DoF, against the estimate
  double gps_drift_per_m = 0.01;        ///< [m/m] estimate's growth since the last accepted fix
  double gps_gate_floor_m = 0.2;        ///< [m] the estimate's own uncertainty, at the least
  /// After this many fixes in a row fail the gate the estimate is the suspect (a long outage):
  /// the next one is taken ungated (its Huber loss still bounds it).
  int gps_reacquire_after = 10;
  double gps_huber = 3.0;               ///< Huber loss scale of a whitened fix residual (quadratic to 3 sigma)
  double heading_sigma_floor_rad = 0.005;  ///< [rad]
  // Loops.
  /// Cauchy loss scale of a whitened loop residual (weight 1/2 at chi2 25); 0 = no loss (a
  /// quadratic loop, for a graph whose loops are all trusted: a very large scale is not the
  /// same, Ceres' Cauchy then rounds each residual's cost to multiples of scale^2 x 2e-16).
  double loop_cauchy = 5.0;
  double loop_gate_chi2 = 22.46;        ///< 99.9 % of chi-square, 6 DoF
  double loop_drift_per_m = 0.02;       ///< [m/m] odometry drift allowed between the loop's ends
  double loop_drift_rad_per_m = 5e-4;   ///< [rad/m]
  double loop_retract_chi2 = 22.46;
  /// Merging finished sessions (graph/joint.hpp): how far [m], [rad] a keyframe may move from
  /// where its own session's solve left it, in that session's frame (its accuracy: the simulated
  /// sessions' ATE is about 0.02 m).
  double merge_session_sigma_m = 0.05, merge_session_sigma_rad = 1e-3;     ///< after a global solve, a loop beyond this leaves

  static Params fromYaml(const config::Section& s);
};

}  // namespace gcslam::graph
