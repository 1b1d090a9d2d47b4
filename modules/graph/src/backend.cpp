#include "gcslam/graph/backend.hpp"

#include <mrpt/topography/conversions.h>

#include <algorithm>
#include <limits>

#include "gcslam/common/so3.hpp"
#include "gcslam/common/time.hpp"

namespace gcslam::graph {

namespace {
constexpr int64_t kOdometryBufferUs = 10'000'000;  ///< [us] odometry kept for the GPS association
constexpr size_t kKeyframeBuffer = 200;            ///< recent keyframes kept for it
constexpr int64_t kMaxFixAfterKeyframeUs = 2'000'000;  ///< [us] a fix attaches within this
}  // namespace

Backend::Backend(const Params& p, Execution global) : graph_(p, global) {}

UpdateResult Backend::addKeyframe(const Keyframe& k) {
  keyframes_.push_back({k.id, k.utime, k.T_odom_body});
  while (keyframes_.size() > kKeyframeBuffer) keyframes_.pop_front();
  NewValues values;
  Keyframe& v = values.keyframes.emplace_back();  // without the cloud, which the graph does not use
  v.id = k.id;
  v.utime = k.utime;
  v.T_odom_body = k.T_odom_body;
  v.rel_covariance = k.rel_covariance;
  NewFactors f;
  std::swap(f, factors_);
  return graph_.update(f, values);
}

std::optional<Eigen::Isometry3d> Backend::odometryAt(int64_t utime) const {
  if (odometry_.empty() || utime < odometry_.front().utime || utime > odometry_.back().utime) return std::nullopt;
  auto b = std::lower_bound(odometry_.begin(), odometry_.end(), utime,
                            [](const StampedPose& p, int64_t u) { return p.utime < u; });
  if (b->utime == utime || b == odometry_.begin()) return b->T;
  const auto& a = *(b - 1);
  const double f = static_cast<double>(utime - a.utime) / static_cast<double>(b->utime - a.utime);
  // Linear in position, along the geodesic in rotation.
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = (1 - f) * a.T.translation() + f * b->T.translation();
  T.linear() = a.T.linear() * expSO3(f * logSO3(a.T.linear().transpose() * b->T.linear()));
  return T;
}

StampedPose Backend::addOdometry(const StampedPose& pose) {
  if (odometry_.empty() || pose.utime > odometry_.back().utime) odometry_.push_back(pose);
  while (odometry_.size() > 2 && odometry_.back().utime - odometry_.front().utime > kOdometryBufferUs)
    odometry_.pop_front();
  attachGps();
  return StampedPose{pose.utime, graph_.mapFromOdom() * pose.T};
}

void Backend::addGps(const GpsFix& fix) {
  gps_waiting_.push_back(fix);
  attachGps();
}

void Backend::attachGps() {
  while (!gps_waiting_.empty()) {
    const GpsFix& fix = gps_waiting_.front();
    if (odometry_.empty() || odometry_.back().utime < fix.utime) return;  // the odometry has not passed it yet
    const auto T_odom_fix = odometryAt(fix.utime);
    // The newest keyframe at or before the fix.
    auto kf = std::find_if(keyframes_.rbegin(), keyframes_.rend(), [&](const KeyframeAt& k) { return k.utime <= fix.utime; });
    if (!T_odom_fix || kf == keyframes_.rend() || fix.utime - kf->utime > kMaxFixAfterKeyframeUs) {
      ++gps_unattached_;
      gps_waiting_.pop_front();
      continue;
    }
    if (!enu_origin_ && fix.fix_type != FixType::None && fix.cov_enu.allFinite() && fix.cov_enu.diagonal().minCoeff() > 0)
      enu_origin_ = Eigen::Vector3d(fix.latitude_deg, fix.longitude_deg, fix.altitude_m);
    GpsIn g;
    g.utime = fix.utime;
    g.keyframe_id = kf->id;
    g.cov_enu = fix.cov_enu;
    g.fix = fix.fix_type;
    g.T_keyframe_fix = kf->T_odom_body.inverse() * *T_odom_fix;
    g.heading_enu_rad = fix.heading_enu_rad;
    g.heading_sigma_rad = fix.heading_sigma_rad;
    if (enu_origin_) {
      mrpt::math::TPoint3D enu;
      mrpt::topography::geodeticToENU_WGS84(
          mrpt::topography::TGeodeticCoords(fix.latitude_deg, fix.longitude_deg, fix.altitude_m), enu,
          mrpt::topography::TGeodeticCoords((*enu_origin_)[0], (*enu_origin_)[1], (*enu_origin_)[2]));
      g.p_enu = Eigen::Vector3d(enu.x, enu.y, enu.z);
    } else {
      g.p_enu.setConstant(std::numeric_limits<double>::quiet_NaN());  // the graph rejects it, counted
    }
    factors_.gps.push_back(g);
    gps_waiting_.pop_front();
  }
}

UpdateResult Backend::finish() {
  attachGps();
  if (!factors_.gravity.empty() || !factors_.gps.empty() || !factors_.loops.empty() || !factors_.map_matches.empty()) {
    NewFactors f;
    std::swap(f, factors_);
    graph_.update(f, NewValues{});
  }
  return graph_.finish();
}

}  // namespace gcslam::graph
