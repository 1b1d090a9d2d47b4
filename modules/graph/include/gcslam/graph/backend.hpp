#pragma once
// The graph module as its node sees it (no LCM): the streams of keyframes, odometry poses,
// gravity measurements, GPS fixes and loop closures in, one PoseGraph::update per keyframe,
// and the corrected pose of every odometry message out.
//
// - Gravity and loops wait for the next keyframe's update (gravity of keyframe k arrives just
//   after it and joins the update of keyframe k + 1; k is in the active window then).
// - A GPS fix waits until the odometry has passed its time, then attaches to the newest
//   keyframe at or before it, with the odometry's motion from that keyframe to the fix
//   (interpolated between scans); its position goes into the local ENU frame of the first
//   good fix (mrpt::topography, WGS84).
// - The corrected pose is T_map_odom T_odom_body, T_map_odom that of the newest keyframe.
#include <deque>
#include <optional>

#include "gcslam/graph/graph.hpp"

namespace gcslam::graph {

class Backend {
 public:
  /// `global`: where the graph's global solves run (Inline for gcslam run).
  Backend(const Params& p, Execution global);

  /// Adds a keyframe and updates the graph with everything queued.
  UpdateResult addKeyframe(const Keyframe& k);
  /// Returns the odometry pose corrected into the map (GCSLAM_POSE).
  StampedPose addOdometry(const StampedPose& pose);
  void addGravity(const GravityMeasurement& g) { factors_.gravity.push_back(g); }
  void addLoop(const LoopClosure& l) { factors_.loops.push_back(l); }
  void addMapMatch(const MapMatch& m) { factors_.map_matches.push_back(m); }
  PoseGraph& graph() { return graph_; }
  void addGps(const GpsFix& fix);
  /// End of input: the queued factors in, then the whole graph solved.
  UpdateResult finish();

  const PoseGraph& graph() const { return graph_; }
  /// GPS fixes dropped before the graph saw them (before the first keyframe, no odometry), with
  /// the reason of the last one.
  int64_t gpsUnattached() const { return gps_unattached_; }

 private:
  /// What the GPS association needs of a keyframe.
  struct KeyframeAt {
    int64_t id = 0, utime = 0;
    Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
  };
  void attachGps();
  std::optional<Eigen::Isometry3d> odometryAt(int64_t utime) const;

  PoseGraph graph_;
  NewFactors factors_;
  std::deque<StampedPose> odometry_;      ///< recent odometry poses (T_odom_body)
  std::deque<KeyframeAt> keyframes_;      ///< recent keyframes, for the GPS association
  std::deque<GpsFix> gps_waiting_;        ///< until the odometry passes them
  std::optional<Eigen::Vector3d> enu_origin_;  ///< lat [deg], lon [deg], height [m] of the first fix
  int64_t gps_unattached_ = 0;
};

}  // namespace gcslam::graph
