#pragma once
// Turns what the stack publishes (plain structs, converted by the node) into the scene: a
// keyframe's cloud becomes a map chunk placed at its odometry pose moved by the newest
// correction until the graph's path places it; a scan is placed at the odometry pose of its
// sweep; GPS fixes go into the local ENU frame of the first fix and are aligned to the
// trajectory (yaw and translation, least squares) so the page can draw them in the map.
#include <deque>
#include <map>
#include <optional>

#include "gcslam/common/types.hpp"
#include "gcslam/view/scene.hpp"

namespace gcslam::view {

/// A scan as the viewer needs it: its points already thinned (the node copies only the ones
/// it keeps out of the message, the expensive part at 64 beams).
struct ScanIn {
  int64_t utime = 0;  ///< [us] sweep start
  float sweep_duration = 0.1f;  ///< [s]
  Eigen::Isometry3d T_body_lidar = Eigen::Isometry3d::Identity();
  std::vector<PointXYZI> points;  ///< LiDAR frame
};

class Assembler {
 public:
  explicit Assembler(Scene& scene) : scene_(scene) {}

  void keyframe(int64_t id, int64_t utime, const Eigen::Isometry3d& T_odom_body, std::vector<PointXYZI> body_points);
  void path(std::vector<KeyframePose> poses);
  void odometry(const StampedPose& T_odom_body);
  void pose(const StampedPose& T_map_body);
  void scan(ScanIn s);
  void loop(const LoopEdge& l);
  void gps(const GpsFix& f);
  void status(ModuleStatus s) { scene_.setStatus(std::move(s)); }

  /// The map -> ENU fit of the fixes so far (refitted every `refit_every` fixes).
  const GpsAlignment& gpsAlignment() const { return alignment_; }
  /// Fits the alignment now (the end of a finished run's fixes).
  void fitGpsNow() { fitGps(); }
  static constexpr int kRefitEvery = 10;
  static constexpr double kMinSpreadM = 5.0;  ///< [m] route spread before the yaw is fitted

 private:
  void placeScan(ScanIn s, const Eigen::Isometry3d& T_odom_body);
  void fitGps();

  Scene& scene_;
  std::map<int64_t, Eigen::Isometry3d> keyframe_odom_;  ///< T_odom_body of each keyframe
  Eigen::Isometry3d T_map_odom_ = Eigen::Isometry3d::Identity();
  std::deque<StampedPose> recent_odometry_;  ///< for placing scans
  std::optional<ScanIn> pending_scan_;
  int scans_without_odometry_ = 0;
  std::vector<StampedPose> track_;  ///< corrected poses (or odometry), for the GPS fit
  bool track_is_pose_ = false;
  std::optional<Eigen::Vector3d> enu_origin_;  ///< lat [deg], lon [deg], height [m]
  std::vector<GpsPoint> fixes_;
  GpsAlignment alignment_;
};

/// p_enu = Rz(yaw) p_map + t over matched pairs (weights w, common fitYawTranslation); nullopt
/// for fewer than 3 pairs or a route within `min_spread_m` of its start horizontally.
std::optional<GpsAlignment> fitGpsAlignment(const std::vector<Eigen::Vector3d>& map,
                                            const std::vector<Eigen::Vector3d>& enu, const std::vector<double>& w,
                                            double min_spread_m);

}  // namespace gcslam::view
