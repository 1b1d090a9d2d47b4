#pragma once
// Trajectory metrics with the field's definitions: evo's APE/RPE (translation part), Umeyama
// alignment, and the KITTI odometry devkit's segment metric. Formulas: modules/eval/README.md.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam::eval {

/// SE3, Sim3: Umeyama on the positions; Origin: the whole first pose (evo's --align_origin);
/// OriginYaw: the first pose's position and yaw (gravity-aligned frames); None.
enum class Align { SE3, Sim3, Origin, OriginYaw, None };
Align parseAlign(const std::string& text);  ///< se3, sim3, origin, origin-yaw, none
const char* toString(Align a);

/// Statistics of a sample, as evo prints them (std is the population standard deviation).
struct Stats {
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0;
  int64_t n = 0;
};
Stats statsOf(std::vector<double> values);

/// x -> s R x + t.
struct Sim3 {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double s = 1.0;
  Eigen::Vector3d apply(const Eigen::Vector3d& x) const { return s * R * x + t; }
  /// Applies to a pose: rotation R R_p, translation s R t_p + t.
  Eigen::Isometry3d apply(const Eigen::Isometry3d& T) const;
};

/// Least-squares similarity (or rigid, without scale) mapping `from` onto `to` (Umeyama 1991).
/// Throws std::invalid_argument for fewer than 3 pairs or mismatched sizes.
Sim3 umeyama(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to,
             bool with_scale);

/// Ground truth and estimate paired pose by pose.
struct Matched {
  std::vector<StampedPose> gt, est;
};

/// Pairs each estimate with the ground-truth pose nearest in time, within `max_dt_s`; each
/// ground-truth pose is used at most once (evo's association).
Matched associateByTime(const std::vector<StampedPose>& gt, const std::vector<StampedPose>& est,
                        double max_dt_s);
/// Pairs by index (KITTI files have no time); the longer one is cut.
Matched associateByIndex(const std::vector<StampedPose>& gt, const std::vector<StampedPose>& est);

/// The alignment of the estimate onto the ground truth.
Sim3 alignment(const Matched& m, Align mode);
Matched applyToEstimate(const Matched& m, const Sim3& a);

/// Absolute trajectory error (translation), per pose.
struct AteResult {
  Stats stats;
  std::vector<double> errors;  ///< [m] per matched pose
};
AteResult ate(const Matched& aligned);

enum class DeltaUnit { Frames, Meters };
struct RpeOptions {
  double delta = 1;                     ///< frames or metres travelled on the ground truth
  DeltaUnit unit = DeltaUnit::Frames;
};
/// Relative pose error over consecutive, non-overlapping pairs (evo, all_pairs = false).
struct RpeResult {
  Stats trans_m;     ///< [m]
  Stats trans_pct;   ///< [%] of the ground-truth distance of the pair
  Stats rot_deg;     ///< [deg]
  double delta = 0;
  DeltaUnit unit = DeltaUnit::Frames;
};
RpeResult rpe(const Matched& aligned, const RpeOptions& o);

/// KITTI devkit metric: segments of each length starting every `step` frames.
struct KittiResult {
  double t_rel_pct = 0;             ///< mean translation error over segments [%]
  double r_rel_deg_per_100m = 0;    ///< mean rotation error [deg/100 m]
  int64_t segments = 0;             ///< segments evaluated (0: route shorter than every length)
  std::vector<double> lengths;      ///< [m]
  std::vector<double> t_rel_pct_by_length, r_rel_by_length;
  std::vector<int64_t> segments_by_length;
};
/// Segments start every `step` frames of the whole ground truth `gt`, distances are measured
/// along it, and a segment counts when both its end frames have an estimate in `m` (as the
/// KITTI devkit and kitti-odom-eval do when an estimate skips frames).
KittiResult kittiMetric(const std::vector<StampedPose>& gt, const Matched& m,
                        const std::vector<double>& lengths, int step = 10);
/// The same with the matched ground truth as the whole ground truth.
KittiResult kittiMetric(const Matched& m, const std::vector<double>& lengths, int step = 10);
std::vector<double> kittiDefaultLengths();  ///< 100, 200, ..., 800 m

/// Height after alignment, and the warping figure for a route that ends where it started.
struct VerticalResult {
  Stats abs_err;                     ///< |z_est - z_gt| [m]
  double start_end_height_m = 0;     ///< z_est(end) - z_est(start) [m]
  double gt_start_end_height_m = 0;  ///< the same on the ground truth [m]
  bool closed_route = false;         ///< ground truth ends within 5 m (horizontal) of its start
  bool warped = false;               ///< closed route and |start_end_height_m| > 2 m
};
VerticalResult vertical(const Matched& aligned);

/// Length of the path through the matched ground-truth positions [m].
double pathLength(const Matched& m);

}  // namespace gcslam::eval
