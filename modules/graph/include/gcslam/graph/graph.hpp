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
// GPS alignment, the whole graph is solved on a worker thread from a snapshot; its result
// replaces the snapshot's keyframes and moves those added since with the correction of the
// newest one. `mode: batch` solves the whole graph at every update instead.
#include <Eigen/Geometry>

#include <cstdint>
#include <deque>
#include <future>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/types.hpp"

namespace ceres {
class CostFunction;
class LossFunction;
class Manifold;
}  // namespace ceres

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
  /// With `deterministic` (gcslam run), a global solve is applied exactly this many keyframes
  /// after it started (waiting for it if need be); otherwise as soon as it is done.
  int global_apply_after_keyframes = 10;
  bool deterministic = false;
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
  double loop_retract_chi2 = 22.46;     ///< after a global solve, a loop beyond this leaves

  static Params fromYaml(const config::Section& s);
};

/// A keyframe from the odometry: its pose in the odom frame and its relative covariance.
struct KeyframeIn {
  int64_t id = 0, utime = 0;
  Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
  Eigen::Matrix<double, 6, 6> rel_covariance = Eigen::Matrix<double, 6, 6>::Identity();  ///< (x y z rx ry rz)
};

struct GravityIn {
  int64_t keyframe_id = 0;
  Eigen::Vector3d up_body = Eigen::Vector3d::UnitZ();  ///< unit, IMU frame
  double sigma_rad = 0;
};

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

struct LoopIn {
  int64_t from_id = 0, to_id = 0;
  Eigen::Isometry3d T_from_to = Eigen::Isometry3d::Identity();
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity();  ///< (x y z rx ry rz)
};

struct NewFactors {
  std::vector<GravityIn> gravity;
  std::vector<GpsIn> gps;
  std::vector<LoopIn> loops;
};

struct NewValues {
  std::vector<KeyframeIn> keyframes;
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
  std::vector<std::string> notes;  ///< why factors were rejected or retracted (warnings)
  std::vector<std::string> info;   ///< what else happened (the GPS alignment)
};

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

/// Counters over the whole run.
struct Counters {
  int64_t gravity = 0, gravity_unmatched = 0, gps_added = 0, gps_rejected = 0, gps_pending = 0,
          headings = 0, loops_added = 0, loops_rejected = 0, loops_retracted = 0, global_solves = 0,
          keyframes = 0;
};

class PoseGraph {
 public:
  explicit PoseGraph(const Params& p);
  ~PoseGraph();
  PoseGraph(const PoseGraph&) = delete;
  PoseGraph& operator=(const PoseGraph&) = delete;

  UpdateResult update(const NewFactors& factors, const NewValues& values, const UpdateOptions& options = {});
  /// Waits for a running global solve, then solves the whole graph once more (end of input).
  UpdateResult finish();
  /// The same factors solved at once from the odometry's initial guess (every keyframe chained
  /// from the first by its odometry, the tilt offset at 0): the batch optimum of this graph,
  /// for comparing the incremental result with (benchmarks, tests).
  UpdateResult solveFromOdometry(int iterations);

  size_t size() const { return keyframes_.size(); }
  /// T_map_body of every keyframe, in id order.
  std::vector<StampedPose> trajectory() const;
  std::vector<int64_t> ids() const;
  std::optional<Eigen::Isometry3d> pose(int64_t id) const;
  /// T_map_odom of the newest keyframe: how to correct an odometry pose into the map.
  Eigen::Isometry3d mapFromOdom() const;
  const TiltOffset& tiltOffset() const { return tilt_; }
  /// The map-to-ENU yaw [rad] and offset [m], once the GPS alignment exists.
  std::optional<std::pair<double, Eigen::Vector3d>> enuAlignment() const;
  const Counters& counters() const { return counters_; }
  /// Half the sum of the squared whitened residuals of every active factor at the estimate.
  double cost() const;

 private:
  struct Keyframe {
    int64_t id = 0, utime = 0;
    Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
    double p[3] = {0, 0, 0}, q[4] = {0, 0, 0, 1};  ///< the estimate of T_map_body (q: x y z w)
    double path_m = 0;                           ///< [m] odometry path from the first keyframe
    std::vector<int> factors;                    ///< indices into factors_
  };
  struct Factor;
  struct Snapshot;
  struct GlobalJob;

  void addKeyframe(const KeyframeIn& k);
  void addGravity(const GravityIn& g);
  void addGps(const GpsIn& g, UpdateResult& res);
  void addLoop(const LoopIn& l, UpdateResult& res);
  bool initialiseEnu(UpdateResult& res);
  void addGpsFactor(const GpsIn& g, UpdateResult& res, bool gate);
  Factor& newFactor(ceres::CostFunction* cost, ceres::LossFunction* loss, std::vector<int> keyframes,
                    const char* kind);
  void solveLocal(const std::vector<int>& touched, UpdateResult& res);
  void solveAll(UpdateResult& res, int iterations, bool to_the_optimum = false);
  void startGlobal(UpdateResult& res);
  void applyGlobal(GlobalJob& job, UpdateResult& res);
  /// Takes out the loops that disagree with the solved graph; with `solved`, only those the
  /// solve included.
  void retractLoops(UpdateResult& res, const std::vector<const Factor*>* solved = nullptr);
  std::optional<int> indexOf(int64_t id) const;
  double pathBetween(int a, int b) const;

  Params p_;
  std::deque<Keyframe> keyframes_;
  std::map<int64_t, int> index_of_id_;
  std::deque<std::unique_ptr<Factor>> factors_;
  std::unique_ptr<ceres::Manifold> quaternion_manifold_;
  std::unique_ptr<ceres::LossFunction> loop_loss_, gps_loss_;
  double tilt_block_[2] = {0, 0};
  double enu_block_[4] = {0, 0, 0, 0};  ///< psi, t_enu
  bool enu_ready_ = false;
  TiltOffset tilt_;
  Counters counters_;
  std::vector<GravityIn> unmatched_gravity_;  ///< waiting for their keyframe
  std::vector<GpsIn> pending_gps_;            ///< before the ENU alignment
  int64_t last_gps_keyframe_ = -1;            ///< index of the keyframe of the last accepted fix
  int gps_gated_in_a_row_ = 0;
  std::vector<int> moved_;                    ///< keyframes the last update moved
  std::unique_ptr<GlobalJob> job_;
  int since_global_ = 0;
  bool global_wanted_ = false;
};

}  // namespace gcslam::graph
