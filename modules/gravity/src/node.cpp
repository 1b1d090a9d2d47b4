#include "gcslam/gravity/node.hpp"

namespace gcslam::gravity {

GravityNode::GravityNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o)
    : Node(lcm, "gravity", o), core_(p), ch_(ch) {
  subscribe<gcslam::imu_t>(ch.imu, [this](const ImuSample& s) { publishAll(core_.addImu(s)); });
  subscribe<gcslam::odometry_t>(ch.odometry, [this](const OdometryEstimate& e) {
    publishAll(core_.addOdometry({e.utime, e.T_odom_body}));
  });
  subscribe<gcslam::keyframe_t>(
      ch.keyframe, [this](const Keyframe& k) { publishAll(core_.addKeyframe(k.id, k.utime)); },
      [](const gcslam::keyframe_t& m) { return lcm::fromLcm(m, lcm::KeyframeCloud::Skip); });
}

void GravityNode::finish() { publishAll(core_.flush()); }

void GravityNode::publishAll(const Output& out) {
  for (const auto& r : out.rejections)
    warn("keyframe " + std::to_string(r.keyframe_id) + ": no gravity measurement: " + r.reason);
  for (const auto& g : out.measurements) publish(ch_.gravity, lcm::toLcm(g));
}

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  return std::make_unique<GravityNode>(lcm, Params::fromYaml(sc.config.section("gravity")), sc.channels, o);
}

}  // namespace gcslam::gravity
