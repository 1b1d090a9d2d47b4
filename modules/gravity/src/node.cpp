#include "gcslam/gravity/node.hpp"

#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/validate.hpp"
#include "gcslam/gravity_t.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/odometry_t.hpp"

namespace gcslam::gravity {

GravityNode::GravityNode(lcm::LCM& lcm, const Params& p, const Channels& ch, const NodeOptions& o)
    : Node(lcm, "gravity", o), core_(p), ch_(ch) {
  subscribe<gcslam::imu_t>(ch.imu, [this](const gcslam::imu_t& m) {
    const ImuSample s = fromLcm(m);
    const std::string bad = checkImu(s);
    if (!bad.empty()) return drop("IMU at " + std::to_string(s.utime) + ": " + bad);
    publishAll(core_.addImu(s));
  });
  subscribe<gcslam::odometry_t>(ch.odometry, [this](const gcslam::odometry_t& m) {
    const StampedPose p = fromLcm(m);
    if (!isFinite(p.T)) return drop("odometry at " + std::to_string(p.utime) + ": non-finite pose");
    publishAll(core_.addOdometry({p.utime, p.T}));
  });
  subscribe<gcslam::keyframe_t>(ch.keyframe, [this](const gcslam::keyframe_t& m) {
    publishAll(core_.addKeyframe(m.id, m.utime));
  });
}

void GravityNode::finish() { publishAll(core_.flush()); }

void GravityNode::publishAll(const Output& out) {
  for (const auto& r : out.rejections) {
    ++rejected_;
    warn("keyframe " + std::to_string(r.keyframe_id) + ": no gravity measurement: " + r.reason);
  }
  for (const auto& g : out.measurements) {
    gcslam::gravity_t m{};
    m.utime = g.utime;
    m.keyframe_id = g.keyframe_id;
    for (int i = 0; i < 3; ++i) m.up_body[i] = g.up_body[i];
    m.sigma_rad = g.sigma_rad;
    m.weight = 1.0 / (g.sigma_rad * g.sigma_rad);
    m.num_samples = g.num_samples;
    m.window_duration = g.window_s;
    m.gravity_norm_error = g.gravity_norm_error;
    m.specific_force_spread = g.specific_force_spread;
    m.mean_angular_rate = g.mean_angular_rate;
    m.velocity_change_rate = g.velocity_change_rate;
    m.is_static = g.is_static;
    publish(ch_.gravity, m);
  }
}

std::unique_ptr<Node> makeNode(lcm::LCM& lcm, const StackConfig& sc, const NodeOptions& o) {
  return std::make_unique<GravityNode>(lcm, Params::fromYaml(sc.config.section("gravity")), sc.channels, o);
}

}  // namespace gcslam::gravity
