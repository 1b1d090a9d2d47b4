#include "gcslam/odometry/node.hpp"

namespace gcslam::odometry {

OdometryNode::OdometryNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o)
    : Node(lcm, "odometry", o), core_(p), ch_(ch) {
  subscribe<gcslam::lidar_scan_t>(ch.lidar, [this](LidarScan s) { publishAll(core_.addScan(std::move(s))); });
  subscribe<gcslam::imu_t>(ch.imu, [this](const ImuSample& s) { publishAll(core_.addImu(s)); });
  subscribe<gcslam::wheel_odom_t>(ch.wheel, [this](const WheelOdom& w) { publishAll(core_.addWheel(w)); });
}

void OdometryNode::finish() { publishAll(core_.flush()); }

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  return std::make_unique<OdometryNode>(lcm, Params::fromYaml(sc.config.section("odometry")), sc.channels, o);
}

void OdometryNode::publishAll(const std::vector<Result>& results) {
  for (const auto& r : results) {
    if (r.health == OdometryHealth::Lost)
      warn("scan at " + std::to_string(r.utime) + ": too few correspondences, kept the prediction");
    publish(ch_.odometry, lcm::toLcm(r));
    if (r.keyframe) publish(ch_.keyframe, lcm::toLcm(*r.keyframe));
  }
}

}  // namespace gcslam::odometry
