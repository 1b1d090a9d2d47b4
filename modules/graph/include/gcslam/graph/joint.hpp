#pragma once
// Two finished sessions solved as one graph (`gcslam merge`, `--map-mode extend`; no LCM).
//
// Neither session's raw measurements are kept in a run folder, only its solved result: the
// final keyframe poses, levelled by its gravity factors and closed by its loops. So each
// session enters as what it concluded:
//   - a shape factor between consecutive keyframes and between the ends of each of its loops,
//     the relative pose of its own final poses, with the odometry's sigmas (floor + per metre
//     of the path between, the graph's `odometry_sigma_*`): zero at the start, stiff where
//     the session was sure;
//   - a level factor on every keyframe: its final up direction as a gravity measurement of
//     `level_sigma_rad`, so the solve cannot tilt a map gravity has levelled (the product's
//     point: the merged map must not bend);
//   - a session factor on every keyframe: its final pose in its session's frame, a rigid block
//     of the session (A's held, B's free), with `session_sigma_*`: what the session's loops,
//     gravity and GPS made of it. Without them the chain alone is far softer than the session
//     (its odometry sigmas random-walk to decimetres over a kilometre), and the matches' few
//     centimetres of error bent both sessions by 0.15 and 0.39 m on the simulated park;
//   - the verified matches between the sessions as loop factors (their registration's
//     covariance, floored, Cauchy-robust as the graph's loops).
// The first session's first keyframe is held: the merged map keeps the first session's frame,
// so a planner's map of session A stays where it was, moved only by what B's matches show.
// B's placement (from the two matches that confirmed it) is first refined by a rigid fit to
// every match: a wrong start is otherwise taken out by bending both sessions, which the
// shape factors resist only weakly over hundreds of metres.
#include <Eigen/Geometry>

#include <cstdint>
#include <utility>
#include <vector>

#include "gcslam/common/messages.hpp"
#include "gcslam/common/types.hpp"
#include "gcslam/graph/params.hpp"

namespace gcslam::graph {

struct JointSession {
  std::vector<KeyframePose> poses;                ///< final poses in id order, in the session's own frame
  std::vector<std::pair<int64_t, int64_t>> loops;  ///< its accepted loops (ids), kept as shape factors
};

/// A verified match between keyframe `a_id` of session A and `b_id` of session B.
struct JointMatch {
  int64_t a_id = 0, b_id = 0;
  Eigen::Isometry3d T_a_b = Eigen::Isometry3d::Identity();
  Matrix6d covariance = Matrix6d::Identity();  ///< of T_a_b (x y z [m], rx ry rz [rad])
};

struct JointParams {
  double shape_sigma_floor_m = 0.005, shape_sigma_per_m = 0.002;      ///< [m], [m/m]
  double shape_sigma_floor_rad = 2e-4, shape_sigma_rad_per_m = 1e-4;  ///< [rad], [rad/m]
  /// [rad] how level a solved session's keyframes are held (its gravity factors averaged over
  /// many keyframes: 0.06 deg, ten times tighter than one IMU window's measurement)
  double level_sigma_rad = 1e-3;
  double match_sigma_floor_m = 0.005, match_sigma_floor_rad = 2e-4;  ///< [m], [rad] as the graph's loops
  double match_cauchy = 5.0;  ///< Cauchy scale of a whitened match residual
  double session_sigma_m = 0.05, session_sigma_rad = 1e-3;  ///< [m], [rad] a keyframe about its session's solve
  int iterations = 100;

  /// The sigmas of a session's graph settings (`graph` section).
  static JointParams from(const Params& p);
};

struct JointResult {
  std::vector<KeyframePose> a, b;  ///< in A's frame
  double cost_before = 0, cost_after = 0;
  int iterations = 0;
  bool converged = false;
  double moved_a_max_m = 0;  ///< [m] the most a keyframe of A moved
  /// B's placement refined by a yaw-and-translation fit to every match (inliers within three
  /// times the median residual), where the solve starts from
  Eigen::Isometry3d T_a_b_refined = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_a_b_solved = Eigen::Isometry3d::Identity();  ///< B's frame block after the solve
  double moved_b_max_m = 0;  ///< [m] the most one of B moved from T_a_b_refined applied to it
  /// [m] each match's translation residual at the start (T_a_b_refined) and after the solve
  std::vector<double> match_before_m, match_after_m;
};

/// Solves A and B and the matches between them: B placed in A's frame by `T_a_b`, refined by a
/// yaw-and-translation fit to the matches, to start with.
/// Throws std::invalid_argument on an empty session, a match or loop naming an unknown id, or
/// non-finite input.
JointResult solveJoint(const JointSession& a, const JointSession& b, const Eigen::Isometry3d& T_a_b,
                       const std::vector<JointMatch>& matches, const JointParams& p);

}  // namespace gcslam::graph
