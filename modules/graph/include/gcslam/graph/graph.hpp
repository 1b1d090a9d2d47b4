#pragma once
// The pose graph core (no LCM): keyframe poses, odometry between factors, the gravity factor
// with its tilt-offset block, GPS factors with the map-to-ENU block, loop factors, and the
// incremental optimiser. The API follows iSAM2's update(new factors, new values), with a
// result struct saying what changed.
//
// Incremental optimisation (docs/DECISIONS.md 37): every update solves a small problem over
// the active set (the newest `window_keyframes`, every keyframe a new factor touches, those
// the previous update moved) with its neighbours held constant, warm-started; its cost does
// not grow with the graph. Every `global_every_keyframes`, after a loop closure and after the
// GPS alignment, the whole graph is solved from a snapshot (global_solve.hpp: in the caller's
// thread, or on a worker with Execution::Background); its result replaces the snapshot's
// keyframes and moves those added since with the correction of the newest one. `mode: batch`
// solves the whole graph at every update instead. The policies that decide what enters the
// graph live beside it: gps_gate.hpp (GPS and heading gates, the map-to-ENU start-up) and
// tilt_offset.hpp (when the tilt-offset block is estimated).
#include <Eigen/Geometry>

#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/messages.hpp"
#include "gcslam/common/parallel.hpp"
#include "gcslam/common/types.hpp"
#include "gcslam/graph/global_solve.hpp"
#include "gcslam/graph/gps_gate.hpp"
#include "gcslam/graph/params.hpp"
#include "gcslam/graph/tilt_offset.hpp"

namespace ceres {
class CostFunction;
class LossFunction;
class Manifold;
}  // namespace ceres

namespace gcslam::graph {

/// A GPS fix attached to a keyframe: its ENU position (the local frame of the graph's first
/// good fix), covariance and fix type, and where the body was at the fix's time relative to the
/// keyframe (T_keyframe_fix, from the odometry).
struct GpsIn {
  int64_t utime = 0, keyframe_id = 0;
  Eigen::Vector3d p_enu = Eigen::Vector3d::Zero();  ///< [m]
  Eigen::Matrix3d cov_enu = Eigen::Matrix3d::Zero();  ///< [m^2]
  FixType fix = FixType::None;
  Eigen::Isometry3d T_keyframe_fix = Eigen::Isometry3d::Identity();
  std::optional<double> heading_enu_rad;  ///< [rad] dual antenna
  double heading_sigma_rad = 0;
};

struct NewFactors {
  std::vector<GravityMeasurement> gravity;  ///< the graph uses keyframe_id, up_body, sigma_rad
  std::vector<GpsIn> gps;
  std::vector<LoopClosure> loops;           ///< the graph uses from_id, to_id, T_from_to, covariance
  std::vector<MapMatch> map_matches;        ///< keyframes verified against a saved map (anchors)
};

/// New keyframes (their pose in the odom frame and relative covariance; the cloud is not used).
struct NewValues {
  std::vector<Keyframe> keyframes;
};

struct UpdateOptions {
  bool force_global = false;  ///< start a global solve with this update
};

/// What an update did.
struct UpdateResult {
  int keyframes = 0;            ///< in the graph
  int active = 0, boundary = 0; ///< keyframes variable / held constant in the local problem
  int residuals = 0;            ///< in the solved problem
  int iterations = 0;
  double cost = 0;              ///< final cost of the solved problem (half the sum of squares)
  bool global_started = false, global_applied = false;
  int64_t moved = 0;            ///< keyframes moved beyond the thresholds
  double ms = 0;                ///< [ms] wall time of the update
  // Gating, this update.
  int gps_added = 0, gps_rejected = 0, loops_added = 0, loops_rejected = 0, loops_retracted = 0;
  int anchors_added = 0, anchors_rejected = 0;
  bool relocalised = false;  ///< this update moved the graph into the saved map's frame
  std::vector<std::string> notes;  ///< why factors were rejected or retracted (warnings)
  std::vector<std::string> info;   ///< what else happened (the GPS alignment)
};

/// Counters over the whole run.
struct Counters {
  int64_t gravity = 0, gravity_unmatched = 0, gps_added = 0, gps_rejected = 0, gps_pending = 0,
          headings = 0, loops_added = 0, loops_rejected = 0, loops_retracted = 0, global_solves = 0,
          keyframes = 0, anchors_added = 0, anchors_rejected = 0;
};

class PoseGraph {
 public:
  /// `global`: where the global solves run (global_solve.hpp); by default in the caller's
  /// thread, each applied `global_apply_after_keyframes` after it started.
  explicit PoseGraph(const Params& p, Execution global = Execution::Inline);
  ~PoseGraph();
  PoseGraph(const PoseGraph&) = delete;
  PoseGraph& operator=(const PoseGraph&) = delete;

  UpdateResult update(const NewFactors& factors, const NewValues& values, const UpdateOptions& options = {});
  /// Applies a running global solve (waiting for it), then solves the whole graph once more to
  /// its optimum (end of input).
  UpdateResult finish();
  /// The same factors solved at once from the odometry's initial guess (every keyframe chained
  /// from the first by its odometry, the tilt offset at 0): the batch optimum of this graph,
  /// for comparing the incremental result with (benchmarks, tests).
  UpdateResult solveFromOdometry(int iterations);

  size_t size() const { return keyframes_.size(); }
  /// T_map_body of every keyframe, in id order.
  std::vector<StampedPose> trajectory() const;
  std::vector<int64_t> ids() const;
  /// Every keyframe's id, time and T_map_body, in id order (GCSLAM_PATH).
  std::vector<KeyframePose> keyframePoses() const;
  std::optional<Eigen::Isometry3d> pose(int64_t id) const;
  /// T_map_odom of the newest keyframe: how to correct an odometry pose into the map.
  Eigen::Isometry3d mapFromOdom() const;
  const TiltOffset& tiltOffset() const { return tilt_; }
  /// The map-to-ENU yaw [rad] and offset [m], once the GPS alignment exists.
  std::optional<std::pair<double, Eigen::Vector3d>> enuAlignment() const;
  const Counters& counters() const { return counters_; }
  /// Localising in a saved map: the session's own frame until the first relocalising match,
  /// the map's from then on (`frameName()`: "session", then "map").
  void localiseInMap() { in_session_frame_ = true; }
  const char* frameName() const { return in_session_frame_ ? "session" : "map"; }
  /// T_map_session applied when the session was placed in the map (nullopt: not yet, or no map).
  const std::optional<Eigen::Isometry3d>& mapFromSession() const { return T_map_session_; }
  int64_t relocalisedAtUtime() const { return relocalised_at_utime_; }
  /// [us] the keyframe whose update applied the placement: corrected poses up to its time (its
  /// own scan's included) were published in the session's frame.
  int64_t relocalisedAppliedUtime() const { return relocalised_applied_utime_; }
  /// Half the sum of the squared whitened residuals of every active factor at the estimate.
  double cost() const;

 private:
  /// A keyframe in the graph: its odometry pose and the estimate of T_map_body.
  struct Vertex {
    int64_t id = 0, utime = 0;
    Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
    double p[3] = {0, 0, 0}, q[4] = {0, 0, 0, 1};  ///< the estimate of T_map_body (q: x y z w)
    double path_m = 0;                           ///< [m] odometry path from the first keyframe
    std::vector<int> factors;                    ///< indices into factors_
  };
  struct Factor;
  struct Snapshot;
  class Job;

  void addKeyframe(const Keyframe& in);
  void addGravity(const GravityMeasurement& g);
  void addGps(const GpsIn& g, UpdateResult& res);
  void addLoop(const LoopClosure& l, UpdateResult& res);
  /// A loop's or an anchor's square-root information (its covariance, floored) and its gate's
  /// (that covariance plus the odometry's drift over `path_m` of path).
  std::pair<Matrix6d, Matrix6d> loopInformation(const Matrix6d& covariance, double path_m) const;
  /// Moves every keyframe (and the map-to-ENU block) by T_map_session: the session is placed.
  void relocalise(const MapMatch& m, UpdateResult& res);
  void addAnchor(const MapMatch& m, UpdateResult& res);
  bool initialiseEnu(UpdateResult& res);
  void addGpsFactor(const GpsIn& g, UpdateResult& res);
  Factor& newFactor(ceres::CostFunction* cost, ceres::LossFunction* loss, std::vector<int> keyframes,
                    const char* kind);
  void solveLocal(const std::vector<int>& touched, UpdateResult& res);
  void solveAll(UpdateResult& res, int iterations, Tolerance tolerance);
  void startGlobal(UpdateResult& res);
  void applyGlobal(Job& job, UpdateResult& res);
  /// Takes out the loops that disagree with the solved graph; with `solved`, only those the
  /// solve included.
  void retractLoops(UpdateResult& res, const std::vector<const Factor*>* solved = nullptr);
  std::optional<int> indexOf(int64_t id) const;
  double pathBetween(int a, int b) const;

  Params p_;
  std::deque<Vertex> keyframes_;
  std::map<int64_t, int> index_of_id_;
  std::deque<std::unique_ptr<Factor>> factors_;
  std::unique_ptr<ceres::Manifold> quaternion_manifold_;
  std::unique_ptr<ceres::LossFunction> loop_loss_, gps_loss_;
  double tilt_block_[2] = {0, 0};
  double enu_block_[4] = {0, 0, 0, 0};  ///< psi, t_enu
  bool enu_ready_ = false;
  TiltOffset tilt_;
  Counters counters_;
  std::vector<GravityMeasurement> unmatched_gravity_;  ///< waiting for their keyframe
  std::vector<GpsIn> pending_gps_;            ///< before the ENU alignment
  GpsGate gps_gate_;
  bool in_session_frame_ = false;
  std::optional<Eigen::Isometry3d> T_map_session_;
  int64_t relocalised_at_utime_ = 0, relocalised_applied_utime_ = 0;
  int last_anchored_ = -1;  ///< the newest keyframe with an anchor
  std::vector<int> moved_;                    ///< keyframes the last update moved
  bool global_out_ = false;                   ///< a global solve started and not applied yet
  int since_global_ = 0;
  bool global_wanted_ = false;
  /// Last: destroyed first, so that a solve still running ends before the factors it reads go.
  GlobalSolver global_;
};

}  // namespace gcslam::graph
