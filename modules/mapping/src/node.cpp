#include "gcslam/mapping/node.hpp"

#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/validate.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/octomap_t.hpp"
#include "gcslam/path_t.hpp"

namespace gcslam::mapping {

namespace {

std::filesystem::path outputDir(const Params& p, const NodeOptions& o) {
  if (!o.out_dir.empty()) return o.out_dir;
  return p.out_dir;
}

}  // namespace

MappingNode::MappingNode(lcm::LCM& lcm, const Params& p, const Channels& ch, const NodeOptions& o)
    : Node(lcm, "mapping", o), core_(p, outputDir(p, o), o.deterministic), ch_(ch), deterministic_(o.deterministic) {
  if (core_.dir().empty())
    GCSLAM_WARN("mapping", "no output folder (gcslam run's --out or mapping.out_dir): keyframes stay in memory "
                           "and no map files are written");
  subscribe<gcslam::keyframe_t>(ch.keyframe, [this](const gcslam::keyframe_t& m) {
    KeyframeIn k;
    k.id = m.id;
    k.utime = m.utime;
    k.T_odom_body = fromPositionQwxyz(m.position, m.q_wxyz);
    if (!isFinite(k.T_odom_body)) return drop("keyframe " + std::to_string(m.id) + ": non-finite pose");
    if (last_id_ >= 0 && m.id <= last_id_)
      return drop("keyframe " + std::to_string(m.id) + " is not newer than keyframe " + std::to_string(last_id_));
    k.points.reserve(static_cast<size_t>(m.num_points));
    for (int i = 0; i < m.num_points; ++i) {
      if (!std::isfinite(m.x[i]) || !std::isfinite(m.y[i]) || !std::isfinite(m.z[i])) continue;
      k.points.push_back({m.x[i], m.y[i], m.z[i], std::isfinite(m.intensity[i]) ? m.intensity[i] : 0.0f});
    }
    noteRebuild(core_.poll());
    last_insert_ms_ = core_.addKeyframe(std::move(k));
    last_id_ = m.id;
    last_utime_ = m.utime;
    if (core_.publishDue(m.utime)) publishMap(m.utime);
  });
  subscribe<gcslam::path_t>(ch.path, [this](const gcslam::path_t& m) {
    std::vector<std::pair<int64_t, Eigen::Isometry3d>> poses;
    try {
      poses = keyframePoses(m);
    } catch (const std::invalid_argument& e) {
      return drop(e.what());
    }
    const size_t before = core_.occupancy() ? core_.occupancy()->rebuilds().size() : 0;
    core_.setPath(poses);
    if (core_.occupancy() && core_.occupancy()->rebuilds().size() > before) noteRebuild(core_.occupancy()->rebuilds().back());
  });
}

void MappingNode::noteRebuild(const std::optional<RebuildReport>& r) {
  if (!r) return;
  ++rebuilds_;
  last_rebuild_ms_ = r->ms;
  max_rebuild_ms_ = std::max(max_rebuild_ms_, r->ms);
}

void MappingNode::publishMap(int64_t utime) {
  const OccupancyMap* map = core_.occupancy();
  if (!map) return;
  gcslam::octomap_t m{};
  m.utime = utime;
  m.frame_id = "map";
  m.resolution = map->tree().getResolution();
  double x0, y0, z0, x1, y1, z1;
  map->tree().getMetricMin(x0, y0, z0);
  map->tree().getMetricMax(x1, y1, z1);
  m.min_xyz[0] = x0, m.min_xyz[1] = y0, m.min_xyz[2] = z0;
  m.max_xyz[0] = x1, m.max_xyz[1] = y1, m.max_xyz[2] = z1;
  const std::string bytes = map->binary();
  m.num_bytes = static_cast<int32_t>(bytes.size());
  m.data.assign(bytes.begin(), bytes.end());
  publish(ch_.octomap, m);
  ++published_;
}

void MappingNode::finish() {
  try {
    const MapOutputs out = core_.finish();
    if (out.final_rebuild) noteRebuild(out.final_rebuild);
    if (!core_.dir().empty())
      GCSLAM_INFO("mapping", "map of " << core_.store().size() << " keyframes: " << out.cloud.points
                                       << " points in map.pcd, " << out.octomap_leaves << " OctoMap leaves in map.bt ("
                                       << core_.dir().string() << ")");
    // The final map, so a planner that listened gets the end state.
    if (core_.occupancy() && last_id_ >= 0 && core_.params().publish_period_s > 0) publishMap(last_utime_);
  } catch (const std::exception& e) {
    warn(std::string("cannot write the maps: ") + e.what());
  }
}

std::vector<std::pair<std::string, double>> MappingNode::statusValues() const {
  const OccupancyMap* map = core_.occupancy();
  std::vector<std::pair<std::string, double>> v = {
          {"keyframes", static_cast<double>(core_.store().size())},
          {"keyframes_spilled", static_cast<double>(core_.store().spilled())},
          {"store_memory_mb", static_cast<double>(core_.store().bytesInMemory()) / (1024.0 * 1024.0)},
          {"octomap_leaves", map ? static_cast<double>(map->tree().getNumLeafNodes()) : 0.0},
          {"octomap_memory_mb", map ? static_cast<double>(map->tree().memoryUsage()) / (1024.0 * 1024.0) : 0.0},
          {"octomap_published", static_cast<double>(published_)},
          {"rebuilds", static_cast<double>(rebuilds_)}};
  // Times only live: gcslam run's status.json must not depend on the machine (they are in
  // mapping_timing.csv and octomap_rebuilds.csv).
  if (!deterministic_) {
    v.emplace_back("rebuild_last_ms", last_rebuild_ms_);
    v.emplace_back("rebuild_max_ms", max_rebuild_ms_);
    v.emplace_back("insert_last_ms", last_insert_ms_);
  }
  return v;
}

std::unique_ptr<Node> makeNode(lcm::LCM& lcm, const StackConfig& sc, const NodeOptions& o) {
  return std::make_unique<MappingNode>(lcm, Params::fromYaml(sc.config.section("mapping")), sc.channels, o);
}

}  // namespace gcslam::mapping
