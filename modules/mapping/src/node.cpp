#include "gcslam/mapping/node.hpp"

#include "gcslam/mapping/map_files.hpp"

namespace gcslam::mapping {

namespace {

std::filesystem::path outputDir(const Params& p, const lcm::NodeOptions& o) {
  if (!o.out_dir.empty()) return o.out_dir;
  return p.out_dir;
}

}  // namespace

MappingNode::MappingNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o)
    : Node(lcm, "mapping", o), core_(p, outputDir(p, o), o.execution), ch_(ch) {
  if (core_.dir().empty())
    GCSLAM_WARN("mapping", "no output folder (gcslam run's --out or mapping.out_dir): keyframes stay in memory "
                           "and no map files are written");
  subscribe<gcslam::keyframe_t>(ch.keyframe, [this](const Keyframe& k) {
    if (last_id_ >= 0 && k.id <= last_id_)
      return drop("keyframe " + std::to_string(k.id) + " is not newer than keyframe " + std::to_string(last_id_));
    noteRebuild(core_.poll());
    last_insert_ms_ = core_.addKeyframe(k);
    last_id_ = k.id;
    last_utime_ = k.utime;
    if (core_.publishDue(k.utime)) publishMap(k.utime);
  });
  subscribe<gcslam::path_t>(ch.path, [this](const KeyframePath& path) {
    const size_t before = core_.occupancy() ? core_.occupancy()->rebuilds().size() : 0;
    core_.setPath(path.poses);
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
  OctomapBinary m;
  m.utime = utime;
  m.resolution_m = map->tree().getResolution();
  map->tree().getMetricMin(m.min_xyz.x(), m.min_xyz.y(), m.min_xyz.z());
  map->tree().getMetricMax(m.max_xyz.x(), m.max_xyz.y(), m.max_xyz.z());
  m.data = map->binary();
  publish(ch_.octomap, lcm::toLcm(m));
  ++published_;
}

void MappingNode::finish() {
  try {
    const FinishedMap finished = core_.finish();
    if (finished.final_rebuild) noteRebuild(finished.final_rebuild);
    if (!core_.dir().empty()) {
      const WrittenMap out = writeMapFiles(core_.dir(), finished, core_);
      GCSLAM_INFO("mapping", "map of " << core_.store().size() << " keyframes: " << finished.cloud_stats.points
                                       << " points in map.pcd, " << out.octomap_leaves << " OctoMap leaves in map.bt ("
                                       << core_.dir().string() << ")");
    }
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
  if (options().execution == Execution::Background) {
    v.emplace_back("rebuild_last_ms", last_rebuild_ms_);
    v.emplace_back("rebuild_max_ms", max_rebuild_ms_);
    v.emplace_back("insert_last_ms", last_insert_ms_);
  }
  return v;
}

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  return std::make_unique<MappingNode>(lcm, Params::fromYaml(sc.config.section("mapping")), sc.channels, o);
}

}  // namespace gcslam::mapping
