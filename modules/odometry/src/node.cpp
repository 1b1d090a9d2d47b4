#include "gcslam/odometry/node.hpp"

#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/validate.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/odometry_t.hpp"

namespace gcslam::odometry {

OdometryNode::OdometryNode(lcm::LCM& lcm, const Params& p, const Channels& ch, const NodeOptions& o)
    : Node(lcm, "odometry", o), core_(p), ch_(ch) {
  subscribe<gcslam::lidar_scan_t>(ch.lidar, [this](const gcslam::lidar_scan_t& m) {
    LidarScan s = fromLcm(m);
    const std::string bad = checkScanHeader(s);
    if (!bad.empty()) return drop("scan at " + std::to_string(s.utime) + ": " + bad);
    removeNonFinitePoints(s);
    publishAll(core_.addScan(std::move(s)));
  });
  subscribe<gcslam::imu_t>(ch.imu, [this](const gcslam::imu_t& m) {
    const ImuSample s = fromLcm(m);
    const std::string bad = checkImu(s);
    if (!bad.empty()) return drop("IMU at " + std::to_string(s.utime) + ": " + bad);
    publishAll(core_.addImu(s));
  });
  subscribe<gcslam::wheel_odom_t>(ch.wheel, [this](const gcslam::wheel_odom_t& m) {
    const WheelOdom w = fromLcm(m);
    const std::string bad = checkWheel(w);
    if (!bad.empty()) return drop("wheel at " + std::to_string(w.utime) + ": " + bad);
    publishAll(core_.addWheel(w));
  });
}

void OdometryNode::finish() { publishAll(core_.flush()); }

std::unique_ptr<Node> makeNode(lcm::LCM& lcm, const StackConfig& sc, const NodeOptions& o) {
  return std::make_unique<OdometryNode>(lcm, Params::fromYaml(sc.config.section("odometry")), sc.channels, o);
}

void OdometryNode::publishAll(const std::vector<Result>& results) {
  for (const auto& r : results) {
    gcslam::odometry_t m{};
    m.utime = r.utime;
    m.frame_id = "odom";
    m.child_frame_id = "body";
    toPositionQwxyz(r.T_odom_body, m.position, m.q_wxyz);
    for (int i = 0; i < 3; ++i) {
      m.linear_velocity[i] = r.v_body[i];
      m.angular_velocity[i] = r.w_body[i];
    }
    for (int i = 0; i < 36; ++i) m.covariance[i] = r.covariance(i / 6, i % 6);
    m.health = r.health == Health::Ok ? gcslam::odometry_t::HEALTH_OK
               : r.health == Health::Degraded ? gcslam::odometry_t::HEALTH_DEGRADED
               : r.health == Health::Lost ? gcslam::odometry_t::HEALTH_LOST
                                          : gcslam::odometry_t::HEALTH_INITIALISING;
    if (r.health == Health::Lost) warn("scan at " + std::to_string(r.utime) + ": too few correspondences, kept the prediction");
    publish(ch_.odometry, m);
    if (!r.keyframe) continue;
    const Keyframe& kf = *r.keyframe;
    gcslam::keyframe_t k{};
    k.id = kf.id;
    k.utime = kf.utime;
    toPositionQwxyz(kf.T_odom_body, k.position, k.q_wxyz);
    for (int i = 0; i < 36; ++i) k.rel_covariance[i] = kf.rel_covariance(i / 6, i % 6);
    k.num_points = static_cast<int32_t>(kf.cloud.size());
    for (const auto& p : kf.cloud) {
      k.x.push_back(p.x());
      k.y.push_back(p.y());
      k.z.push_back(p.z());
      k.intensity.push_back(0.0f);
    }
    publish(ch_.keyframe, k);
  }
}

}  // namespace gcslam::odometry
