#include "gcslam/graph/node.hpp"

#include <cmath>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/state_io.hpp"

namespace gcslam::graph {

namespace {
// Every input goes into the journal as it arrives (the keyframes without their clouds); a
// resumed graph replays it and is the graph it was.
constexpr lcm::Checkpointed kRaw{lcm::Checkpointed::Journal::Raw, /*drop_seen=*/true};
}  // namespace

GraphNode::GraphNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o)
    : Node(lcm, "graph", o), core_(p, o.execution), ch_(ch) {
  // Live, keyframes the odometry publishes again for a graph that resumed come in id order
  // (lcm::CatchUp), and each goes into the journal when it is added, in that order.
  subscribe<gcslam::keyframe_t>(
      ch.keyframe,
      [this](const Keyframe& k) {
        if (!checkpointing()) return addKeyframe(k);
        for (const Keyframe& next : catch_up_.offer(k)) {
          journalKeyframe(next);
          addKeyframe(next);
        }
      },
      [](const gcslam::keyframe_t& m) { return lcm::fromLcm(m, lcm::KeyframeCloud::Skip); });
  subscribe<gcslam::odometry_t>(
      ch.odometry,
      [this](const OdometryEstimate& e) {
        releaseHeld();
        const StampedPose corrected = core_.addOdometry({e.utime, e.T_odom_body});
        publish(ch_.pose, lcm::toLcm(CorrectedPose{corrected.utime, corrected.T, e.covariance}));
      },
      kRaw);
  subscribe<gcslam::gravity_t>(ch.gravity, [this](const GravityMeasurement& g) { core_.addGravity(g); }, kRaw);
  subscribe<gcslam::gps_fix_t>(ch.gps, [this](const GpsFix& f) { core_.addGps(f); }, kRaw);
  subscribe<gcslam::loop_t>(ch.loop, [this](const LoopClosure& l) { core_.addLoop(l); }, kRaw);
  subscribe<gcslam::map_match_t>(ch.map_match, [this](const MapMatch& m) { core_.addMapMatch(m); }, kRaw);
}

void GraphNode::addKeyframe(const Keyframe& k) {
  report(core_.addKeyframe(k));
  publishPath(k.utime);
}

void GraphNode::releaseHeld() {
  if (!checkpointing()) return;
  for (const Keyframe& next : catch_up_.expire()) {
    journalKeyframe(next);
    addKeyframe(next);
  }
}

bool GraphNode::keepsJournal() const { return checkpointing(); }

void GraphNode::journalKeyframe(const Keyframe& k) {
  // The pose as the graph holds it, bit for bit (an LCM message's quaternion would round it), so
  // that the replayed graph is the graph it was.
  ByteWriter w;
  w.put(k.id), w.put(k.utime);
  state::put(w, k.T_odom_body);
  state::put(w, k.rel_covariance);
  journalRecord(kKeyframe, w.bytes());
}

void GraphNode::replayRecord(const checkpoint::Record& r) {
  if (r.type != kKeyframe) return Node::replayRecord(r);
  ByteReader in(r.payload, "graph journal record at byte " + std::to_string(r.offset) + " (a keyframe)");
  Keyframe k;
  k.id = in.get<int64_t>("the keyframe id");
  k.utime = in.get<int64_t>("the keyframe time");
  k.T_odom_body = state::getIsometry(in, "the keyframe pose");
  k.rel_covariance = state::get<Matrix6d>(in, "the keyframe covariance");
  if (in.remaining() != 0) in.fail(std::to_string(in.remaining()) + " bytes after the keyframe");
  addKeyframe(k);
  catch_up_.handled(k.id);
  resumed_from_utime_ = k.utime;
}

void GraphNode::afterResume() {
  const auto newest = core_.graph().keyframePoses();
  catch_up_.open(newest.empty() ? -1 : newest.back().id);
  const auto& poses = newest;
  GCSLAM_INFO("graph", "the graph of " << poses.size() << " keyframes rebuilt from its journal");
  // A live restart: the mapping and the loop closer get the path at once. gcslam run's cut
  // restored them with the path they had.
  if (!poses.empty() && options().checkpoint.trigger == lcm::CheckpointOptions::Trigger::Module)
    publishPath(poses.back().utime);
}

void GraphNode::report(const UpdateResult& r) {
  if (replaying()) return;  // said before the restart
  for (const auto& n : r.notes) warn(n);
  for (const auto& n : r.info) GCSLAM_INFO("graph", n);
}

void GraphNode::publishPath(int64_t utime) {
  KeyframePath path;
  path.utime = utime;
  path.poses = core_.graph().keyframePoses();
  path.frame_id = core_.graph().frameName();
  publish(ch_.path, lcm::toLcm(path));
}

void GraphNode::finish() {
  report(core_.finish());
  const auto poses = core_.graph().keyframePoses();
  if (!poses.empty()) publishPath(poses.back().utime);
}

std::vector<std::pair<std::string, double>> GraphNode::statusValues() const {
  const PoseGraph& g = core_.graph();
  const auto& c = g.counters();
  const TiltOffset& t = g.tiltOffset();
  std::vector<std::pair<std::string, double>> v = {
      {"keyframes", static_cast<double>(g.size())},
      {"tilt_offset_x_rad", t.d.x()},
      {"tilt_offset_y_rad", t.d.y()},
      {"tilt_offset_sigma_x_rad", t.sigma_known ? t.sigma.x() : NAN},
      {"tilt_offset_sigma_y_rad", t.sigma_known ? t.sigma.y() : NAN},
      {"tilt_offset_observed", t.observed ? 1.0 : 0.0},
      {"gravity_factors", static_cast<double>(c.gravity)},
      {"gps_factors", static_cast<double>(c.gps_added)},
      {"gps_rejected", static_cast<double>(c.gps_rejected)},
      {"gps_unattached", static_cast<double>(core_.gpsUnattached())},
      {"heading_factors", static_cast<double>(c.headings)},
      {"loops_added", static_cast<double>(c.loops_added)},
      {"loops_rejected", static_cast<double>(c.loops_rejected)},
      {"loops_retracted", static_cast<double>(c.loops_retracted)},
      {"global_solves", static_cast<double>(c.global_solves)}};
  if (const auto& T = g.mapFromSession(); T || std::string(g.frameName()) == "session") {
    v.emplace_back("relocalised", T ? 1.0 : 0.0);
    v.emplace_back("relocalised_at_utime", static_cast<double>(g.relocalisedAtUtime()));
    v.emplace_back("relocalised_applied_utime", static_cast<double>(g.relocalisedAppliedUtime()));
    v.emplace_back("anchors", static_cast<double>(c.anchors_added));
    v.emplace_back("anchors_rejected", static_cast<double>(c.anchors_rejected));
  }
  if (const auto enu = g.enuAlignment()) v.emplace_back("map_to_enu_yaw_rad", enu->first);
  return v;
}

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  auto node = std::make_unique<GraphNode>(lcm, Params::fromYaml(sc.config.section("graph")), sc.channels, o);
  if (!sc.runtime.map.empty()) node->localiseInMap();
  return node;
}

}  // namespace gcslam::graph
