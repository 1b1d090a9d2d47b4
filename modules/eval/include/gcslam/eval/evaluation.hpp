#pragma once
// One evaluation of an estimate against ground truth: every metric, as a table and as the
// JSON that other tools and our CI read (keys fixed, see README).
#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/eval/metrics.hpp"

namespace gcslam::eval {

struct EvalOptions {
  Align align = Align::SE3;
  double max_dt_s = 0.01;                        ///< [s] TUM association tolerance
  std::vector<double> segments = kittiDefaultLengths();  ///< [m] KITTI segment lengths
  RpeOptions rpe;
  /// Vertical axis of the trajectories' world frame: z (ours, TUM), or -y for KITTI odometry
  /// ground truth (camera frame, y down). Both trajectories are rotated so that it becomes +z
  /// before anything is computed; only the height metrics and plots depend on it.
  std::string up_axis = "z";
};

/// Rotation of world coordinates that maps `axis` ("x", "-x", "y", "-y", "z", "-z") onto +z.
Eigen::Matrix3d upAxisRotation(const std::string& axis);

struct Evaluation {
  Align align = Align::SE3;
  Sim3 alignment;
  Matched matched;  ///< after alignment
  AteResult ate;
  RpeResult rpe;
  KittiResult kitti;
  VerticalResult z;
  double path_length_m = 0;
  int64_t gt_poses = 0, est_poses = 0;
  std::vector<std::string> warnings;
};

enum class TrajectoryFormat { Tum, Kitti };
/// TUM (8 numbers a line) or KITTI (12), by content. Throws naming the file otherwise.
TrajectoryFormat detectFormat(const std::filesystem::path& path);
std::vector<StampedPose> readTrajectory(const std::filesystem::path& path, TrajectoryFormat* fmt = nullptr);

/// How estimated poses find their ground truth: by time (within EvalOptions::max_dt_s), or by
/// position in the two lists (a trajectory with no time, such as a KITTI file).
enum class Pairing { ByTime, ByIndex };
/// Throws std::runtime_error with a message for the user (no matches, too few poses).
Evaluation evaluate(std::vector<StampedPose> gt, std::vector<StampedPose> est, Pairing pairing, const EvalOptions& o);
/// The first metric of `e` that is not finite (an overflow: coordinates near 1e300), if any.
std::optional<std::string> nonFiniteMetric(const Evaluation& e);
/// Reads both files. Two KITTI files pair by frame index, a KITTI and a TUM file by position,
/// two TUM files by time. A metric that is not finite is an error naming the files.
Evaluation evaluateFiles(const std::filesystem::path& gt, const std::filesystem::path& est,
                         const EvalOptions& o);

/// A trajectory in another run's map frame (a session localised in a saved map, `--map`): it is
/// placed in the ground truth's frame by the SE(3) fit of that run's own trajectory onto its own
/// ground truth, and evaluated there without any fit of its own (o.align is not used). `prior`
/// receives the saved run's evaluation (its ATE is the map's own).
Evaluation evaluateInFrameOf(const std::filesystem::path& gt, const std::filesystem::path& est,
                             const std::filesystem::path& prior_gt, const std::filesystem::path& prior_est,
                             const EvalOptions& o, Evaluation* prior = nullptr);

nlohmann::ordered_json toJson(const Evaluation& e);
std::string toTable(const Evaluation& e);

}  // namespace gcslam::eval
