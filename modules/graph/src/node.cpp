#include "gcslam/graph/node.hpp"

#include <cmath>

#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/validate.hpp"
#include "gcslam/gravity_t.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/loop_t.hpp"
#include "gcslam/path_t.hpp"

namespace gcslam::graph {

namespace {
Eigen::Matrix<double, 6, 6> matrix6(const double* m) {
  Eigen::Matrix<double, 6, 6> M;
  for (int i = 0; i < 36; ++i) M(i / 6, i % 6) = m[i];
  return M;
}
}  // namespace

GraphNode::GraphNode(lcm::LCM& lcm, const Params& p, const Channels& ch, const NodeOptions& o)
    : Node(lcm, "graph", o), core_([&] {
        Params q = p;
        q.deterministic = o.deterministic;
        return q;
      }()),
      ch_(ch) {
  subscribe<gcslam::keyframe_t>(ch.keyframe, [this](const gcslam::keyframe_t& m) {
    KeyframeIn k;
    k.id = m.id;
    k.utime = m.utime;
    k.T_odom_body = fromPositionQwxyz(m.position, m.q_wxyz);
    k.rel_covariance = matrix6(m.rel_covariance);
    if (!isFinite(k.T_odom_body)) return drop("keyframe " + std::to_string(m.id) + ": non-finite pose");
    report(core_.addKeyframe(k));
    publishPath(m.utime);
  });
  subscribe<gcslam::odometry_t>(ch.odometry, [this](const gcslam::odometry_t& m) {
    const StampedPose p = fromLcm(m);
    if (!isFinite(p.T)) return drop("odometry at " + std::to_string(p.utime) + ": non-finite pose");
    const StampedPose corrected = core_.addOdometry(p);
    gcslam::pose_t out{};
    out.utime = corrected.utime;
    out.frame_id = "map";
    out.child_frame_id = "body";
    toPositionQwxyz(corrected.T, out.position, out.q_wxyz);
    for (int i = 0; i < 36; ++i) out.covariance[i] = m.covariance[i];
    publish(ch_.pose, out);
  });
  subscribe<gcslam::gravity_t>(ch.gravity, [this](const gcslam::gravity_t& m) {
    const Eigen::Vector3d up(m.up_body[0], m.up_body[1], m.up_body[2]);
    if (!up.allFinite() || std::abs(up.norm() - 1) > 1e-3 || !(m.sigma_rad > 0) || !std::isfinite(m.sigma_rad))
      return drop("gravity of keyframe " + std::to_string(m.keyframe_id) + ": not a unit up with a positive sigma");
    core_.addGravity({m.keyframe_id, up, m.sigma_rad});
  });
  subscribe<gcslam::gps_fix_t>(ch.gps, [this](const gcslam::gps_fix_t& m) {
    const GpsFix f = fromLcm(m);
    const std::string bad = checkGps(f);
    if (!bad.empty()) return drop("GPS at " + std::to_string(f.utime) + ": " + bad);
    core_.addGps(f);
  });
  subscribe<gcslam::loop_t>(ch.loop, [this](const gcslam::loop_t& m) {
    LoopIn l;
    l.from_id = m.from_id;
    l.to_id = m.to_id;
    l.T_from_to = fromPositionQwxyz(m.position, m.q_wxyz);
    l.covariance = matrix6(m.covariance);
    if (!isFinite(l.T_from_to) || !l.covariance.allFinite())
      return drop("loop " + std::to_string(m.from_id) + " -> " + std::to_string(m.to_id) + ": non-finite");
    core_.addLoop(l);
  });
}

void GraphNode::report(const UpdateResult& r) {
  for (const auto& n : r.notes) warn(n);
  for (const auto& n : r.info) GCSLAM_INFO("graph", n);
}

void GraphNode::publishPath(int64_t utime) {
  const auto ids = core_.graph().ids();
  const auto traj = core_.graph().trajectory();
  gcslam::path_t m{};
  m.utime = utime;
  m.frame_id = "map";
  m.num_poses = static_cast<int32_t>(traj.size());
  m.ids = ids;
  m.utimes.resize(traj.size());
  m.position.assign(traj.size(), std::vector<double>(3));
  m.q_wxyz.assign(traj.size(), std::vector<double>(4));
  for (size_t i = 0; i < traj.size(); ++i) {
    m.utimes[i] = traj[i].utime;
    toPositionQwxyz(traj[i].T, m.position[i].data(), m.q_wxyz[i].data());
  }
  publish(ch_.path, m);
}

void GraphNode::finish() {
  const UpdateResult r = core_.finish();
  report(r);
  const auto traj = core_.graph().trajectory();
  if (!traj.empty()) publishPath(traj.back().utime);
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
  if (const auto enu = g.enuAlignment()) v.emplace_back("map_to_enu_yaw_rad", enu->first);
  return v;
}

std::unique_ptr<Node> makeNode(lcm::LCM& lcm, const StackConfig& sc, const NodeOptions& o) {
  return std::make_unique<GraphNode>(lcm, Params::fromYaml(sc.config.section("graph")), sc.channels, o);
}

}  // namespace gcslam::graph
