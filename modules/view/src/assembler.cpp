#include "gcslam/view/assembler.hpp"

#include "gcslam/common/se3.hpp"

#include <mrpt/topography/conversions.h>

#include <algorithm>
#include <cmath>

namespace gcslam::view {
namespace {

constexpr size_t kRecentOdometry = 64;

/// The position of `track` at `utime`, linearly interpolated; nullopt outside it.
std::optional<Eigen::Vector3d> positionAt(const std::vector<StampedPose>& track, int64_t utime) {
  if (track.empty() || utime < track.front().utime || utime > track.back().utime) return std::nullopt;
  auto it = std::lower_bound(track.begin(), track.end(), utime,
                             [](const StampedPose& p, int64_t t) { return p.utime < t; });
  if (it->utime == utime || it == track.begin()) return it->T.translation();
  const auto& a = *(it - 1);
  const double s = double(utime - a.utime) / double(it->utime - a.utime);
  return (1 - s) * a.T.translation() + s * it->T.translation();
}

}  // namespace

std::optional<GpsAlignment> fitGpsAlignment(const std::vector<Eigen::Vector3d>& map,
                                            const std::vector<Eigen::Vector3d>& enu, const std::vector<double>& w,
                                            double min_spread_m) {
  if (map.size() < 3) return std::nullopt;
  double spread = 0;
  for (const auto& p : map) spread = std::max(spread, (p - map.front()).head<2>().norm());
  if (spread < min_spread_m) return std::nullopt;
  const YawTranslation f = fitYawTranslation(map, enu, w);
  return GpsAlignment{true, f.yaw, f.t};
}

void Assembler::keyframe(int64_t id, int64_t utime, const Eigen::Isometry3d& T_odom_body,
                         std::vector<PointXYZI> body_points) {
  keyframe_odom_[id] = T_odom_body;
  ChunkData c;
  c.id = id;
  c.utime = utime;
  c.T_map_chunk = T_map_odom_ * T_odom_body;
  c.points = std::move(body_points);
  scene_.addChunk(std::move(c));
}

void Assembler::path(std::vector<KeyframePose> poses) {
  // The newest keyframe the graph placed and whose odometry pose is known gives the correction
  // for keyframes it has not placed yet (as the mapping module does).
  for (auto it = poses.rbegin(); it != poses.rend(); ++it) {
    const auto k = keyframe_odom_.find(it->id);
    if (k == keyframe_odom_.end()) continue;
    T_map_odom_ = it->T_map_body * k->second.inverse();
    break;
  }
  scene_.setKeyframes(std::move(poses));
}

void Assembler::odometry(const StampedPose& T_odom_body) {
  scene_.addTrajectoryPoint(TrajectoryKind::Odometry, T_odom_body.utime, T_odom_body.T.translation());
  recent_odometry_.push_back(T_odom_body);
  if (recent_odometry_.size() > kRecentOdometry) recent_odometry_.pop_front();
  if (!track_is_pose_ && (track_.empty() || T_odom_body.utime > track_.back().utime)) track_.push_back(T_odom_body);
  if (pending_scan_ && T_odom_body.utime >= pending_scan_->utime) {
    placeScan(std::move(*pending_scan_), T_odom_body.T);
    pending_scan_.reset();
  }
}

void Assembler::pose(const StampedPose& T_map_body) {
  scene_.addTrajectoryPoint(TrajectoryKind::Pose, T_map_body.utime, T_map_body.T.translation());
  if (!track_is_pose_) {  // corrected poses replace the odometry as what the GPS is fitted to
    track_.clear();
    track_is_pose_ = true;
  }
  if (track_.empty() || T_map_body.utime > track_.back().utime) track_.push_back(T_map_body);
}

void Assembler::scan(ScanIn s) {
  // The odometry reports a scan after it processed it, at a time within its sweep.
  for (const auto& o : recent_odometry_)
    if (o.utime >= s.utime && o.utime <= s.utime + int64_t(1e6 * s.sweep_duration)) {
      placeScan(std::move(s), o.T);
      return;
    }
  if (recent_odometry_.empty() && ++scans_without_odometry_ >= 3) {  // no odometry running
    placeScan(std::move(s), Eigen::Isometry3d::Identity());
    return;
  }
  pending_scan_ = std::move(s);  // a newer scan replaces one still waiting: only the newest is shown
}

void Assembler::placeScan(ScanIn s, const Eigen::Isometry3d& T_odom_body) {
  ScanData d;
  d.utime = s.utime;
  d.T_map_lidar = T_map_odom_ * T_odom_body * s.T_body_lidar;
  d.points = std::move(s.points);
  scene_.setScan(std::move(d));
}

void Assembler::loop(const LoopEdge& l) { scene_.addLoop(l); }

void Assembler::gps(const GpsFix& f) {
  if (f.fix_type == FixType::None || !std::isfinite(f.latitude_deg) || !std::isfinite(f.longitude_deg) ||
      !std::isfinite(f.altitude_m))
    return;
  if (!enu_origin_) enu_origin_ = Eigen::Vector3d(f.latitude_deg, f.longitude_deg, f.altitude_m);
  mrpt::math::TPoint3D enu;
  mrpt::topography::geodeticToENU_WGS84(
      mrpt::topography::TGeodeticCoords(f.latitude_deg, f.longitude_deg, f.altitude_m), enu,
      mrpt::topography::TGeodeticCoords((*enu_origin_)[0], (*enu_origin_)[1], (*enu_origin_)[2]));
  GpsPoint g;
  g.utime = f.utime;
  g.enu = Eigen::Vector3d(enu.x, enu.y, enu.z);
  const double var_h = f.cov_enu(0, 0) + f.cov_enu(1, 1);
  g.sigma_h = std::isfinite(var_h) && var_h > 0 ? float(std::sqrt(var_h / 2)) : float(fixTypeSigmaM(f.fix_type));
  g.fix = static_cast<uint8_t>(f.fix_type);
  fixes_.push_back(g);
  scene_.addGps(g);
  if (fixes_.size() % kRefitEvery == 0) fitGps();
}

void Assembler::fitGps() {
  std::vector<Eigen::Vector3d> map, enu;
  std::vector<double> w;
  for (const auto& g : fixes_)
    if (const auto p = positionAt(track_, g.utime)) {
      map.push_back(*p);
      enu.push_back(g.enu);
      w.push_back(1.0 / std::max(1e-4, double(g.sigma_h) * g.sigma_h));
    }
  if (const auto a = fitGpsAlignment(map, enu, w, kMinSpreadM)) {
    alignment_ = *a;
    scene_.setGpsAlignment(alignment_);
  }
}

}  // namespace gcslam::view
