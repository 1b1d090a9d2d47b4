#include "gcslam/gravity/node.hpp"

namespace gcslam::gravity {

namespace {
constexpr lcm::Checkpointed kSeen{lcm::Checkpointed::Journal::No, /*drop_seen=*/true};
}  // namespace

GravityNode::GravityNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o)
    : Node(lcm, "gravity", o), core_(p), ch_(ch) {
  subscribe<gcslam::imu_t>(ch.imu, [this](const ImuSample& s) { publishAll(core_.addImu(s)); }, kSeen);
  subscribe<gcslam::odometry_t>(
      ch.odometry, [this](const OdometryEstimate& e) { publishAll(core_.addOdometry({e.utime, e.T_odom_body})); },
      kSeen);
  subscribe<gcslam::keyframe_t>(
      ch.keyframe, [this](const Keyframe& k) { publishAll(core_.addKeyframe(k.id, k.utime)); },
      [](const gcslam::keyframe_t& m) { return lcm::fromLcm(m, lcm::KeyframeCloud::Skip); }, kSeen);
}

std::string GravityNode::saveState() const {
  ByteWriter w;
  const bool cut = options().checkpoint.trigger == lcm::CheckpointOptions::Trigger::Runner;
  core_.save(w, cut ? Extractor::ImuBuffer::Keep : Extractor::ImuBuffer::Leave);
  return w.bytes();
}

void GravityNode::loadState(const std::string& state, uint32_t, const std::string& file) {
  ByteReader r(state, file);
  core_.restore(r);
}

void GravityNode::finish() { publishAll(core_.flush()); }

void GravityNode::publishAll(const Output& out) {
  for (const auto& r : out.rejections)
    warn("keyframe " + std::to_string(r.keyframe_id) + ": no gravity measurement: " + r.reason);
  for (const auto& g : out.measurements) publish(ch_.gravity, lcm::toLcm(g));
  // A keyframe measured (or refused): its state is worth keeping.
  if (!out.measurements.empty() || !out.rejections.empty()) saveStateNow();
}

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  return std::make_unique<GravityNode>(lcm, Params::fromYaml(sc.config.section("gravity")), sc.channels, o);
}

}  // namespace gcslam::gravity
