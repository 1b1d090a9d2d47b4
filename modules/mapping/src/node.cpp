#include "gcslam/mapping/node.hpp"

#include <malloc.h>
#include <octomap/OcTree.h>

#include <chrono>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/state_io.hpp"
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
    if (checkpointing()) {
      // Live: keyframes the odometry publishes again for a module that resumed come in id order.
      for (const Keyframe& next : catch_up_.offer(k)) addKeyframe(next);
      return;
    }
    if (last_id_ >= 0 && k.id <= last_id_)
      return drop("keyframe " + std::to_string(k.id) + " is not newer than keyframe " + std::to_string(last_id_));
    addKeyframe(k);
  });
  subscribe<gcslam::path_t>(ch.path, [this](const KeyframePath& path) {
    for (const Keyframe& next : catch_up_.expire()) addKeyframe(next);
    const size_t before = core_.occupancy() ? core_.occupancy()->rebuilds().size() : 0;
    const Eigen::Isometry3d before_T = core_.mapFromOdom();
    core_.setPath(path.poses);
    if (publish_pending_ && publishAffordable()) publishMap(last_utime_);
    if (checkpointing() && !core_.mapFromOdom().isApprox(before_T, 0.0)) {
      ByteWriter w;
      state::put(w, core_.mapFromOdom());
      journalRecord(kMapFromOdom, w.bytes());
    }
    if (core_.occupancy() && core_.occupancy()->rebuilds().size() > before) noteRebuild(core_.occupancy()->rebuilds().back());
  });
  // A rebuild applied or a whole map published keeps the handler busy for up to seconds on a
  // large map: LCM's default queue of 30 messages lost keyframes in the hour's soak.
  setQueueCapacity(ch.keyframe, core_.params().queue_keyframes);
  setQueueCapacity(ch.path, core_.params().queue_paths);
}

void MappingNode::addKeyframe(const Keyframe& k) {
  noteRebuild(core_.poll());
  if (checkpointing() && !write_through_ && checkpointWriter()) {
    core_.writeThrough(checkpointWriter());
    write_through_ = true;
  }
  if (checkpointing()) {
    ByteWriter w;
    w.put(k.id);
    w.put(k.utime);
    state::put(w, k.T_odom_body);
    state::put(w, core_.placeNew(k.id, k.T_odom_body));
    journalRecord(kKeyframe, w.bytes());
  }
  if (last_id_ >= 0 && k.id > last_id_ + 1) {
    missed_ += k.id - last_id_ - 1;
    warn("keyframes " + std::to_string(last_id_ + 1) + (k.id > last_id_ + 2 ? " to " + std::to_string(k.id - 1) : "") +
         " never reached the mapping (LCM's queue full while it was busy, or the network): the maps lack them");
  }
  // A rebuild held back for its period may start (and, inline, be applied) with this keyframe.
  const size_t before = core_.occupancy() ? core_.occupancy()->rebuilds().size() : 0;
  last_insert_ms_ = core_.addKeyframe(k);
  if (core_.occupancy() && core_.occupancy()->rebuilds().size() > before) noteRebuild(core_.occupancy()->rebuilds().back());
  last_id_ = k.id;
  last_utime_ = k.utime;
  if (core_.publishDue(k.utime)) {
    if (publish_pending_) ++publish_deferred_;  // the one before never went out: superseded
    publish_pending_ = true;
  }
  if (publish_pending_ && publishAffordable()) publishMap(k.utime);
}

bool MappingNode::publishAffordable() const {
  // gcslam run publishes on message time alone (its output must not depend on the machine).
  if (options().execution != Execution::Background) return true;
  return publish_pace_.due();
}

MappingNode::~MappingNode() {
  // The checkpoint writer's jobs mark the store's slots: they end before the store does.
  drainCheckpoint();
}

void MappingNode::replayRecord(const checkpoint::Record& r) {
  ByteReader in(r.payload, "mapping journal record at byte " + std::to_string(r.offset));
  if (r.type == kMapFromOdom) {
    core_.restoreMapFromOdom(state::getIsometry(in, "T_map_odom"));
    return;
  }
  if (r.type != kKeyframe) Node::replayRecord(r);
  const auto id = in.get<int64_t>("the keyframe id");
  const auto utime = in.get<int64_t>("the keyframe time");
  const Eigen::Isometry3d T_odom_body = state::getIsometry(in, "T_odom_body");
  const Eigen::Isometry3d T_cast = state::getIsometry(in, "the cast pose");
  if (last_id_ >= 0 && id <= last_id_)
    throw std::runtime_error(in.name() + ": keyframe " + std::to_string(id) + " after " + std::to_string(last_id_));
  try {
    core_.restoreKeyframe(id, utime, T_odom_body, T_cast);
  } catch (const std::exception& e) {
    // Journaled, but the crash came before its cloud reached the disk: the keyframe in flight.
    if (lost_on_resume_++ == 0) lost_first_ = e.what();
    return;
  }
  last_id_ = id;
  last_utime_ = utime;
  catch_up_.handled(id);
  core_.publishDue(utime);  // the map's publishing clock as it was
}

std::string MappingNode::saveState() const {
  ByteWriter w;
  w.put(published_), w.put(rebuilds_);
  w.put(last_rebuild_ms_), w.put(max_rebuild_ms_);
  const std::vector<RebuildReport> none;
  state::putAll(w, core_.occupancy() ? core_.occupancy()->rebuilds() : none, [](ByteWriter& o, const RebuildReport& r) {
    o.put(static_cast<uint64_t>(r.blocks)), o.put(static_cast<uint64_t>(r.keyframes)), o.put(static_cast<uint64_t>(r.moved));
    o.put(r.ms);
  });
  const OccupancyMap* map = core_.occupancy();
  w.put(map ? map->lastStartUtime() : int64_t(-1));
  return w.bytes();
}

void MappingNode::loadState(const std::string& state, uint32_t version, const std::string& file) {
  ByteReader r(state, file);
  published_ = r.get<int64_t>("the maps published");
  rebuilds_ = r.get<int64_t>("the rebuilds");
  last_rebuild_ms_ = r.get<double>("the last rebuild's time");
  max_rebuild_ms_ = r.get<double>("the longest rebuild's time");
  std::vector<RebuildReport> reports;
  state::getAll(r, 4 * sizeof(uint64_t), "the rebuilds", reports, [](ByteReader& i) {
    RebuildReport x;
    x.blocks = static_cast<size_t>(i.get<uint64_t>("a rebuild's blocks"));
    x.keyframes = static_cast<size_t>(i.get<uint64_t>("a rebuild's keyframes"));
    x.moved = static_cast<size_t>(i.get<uint64_t>("a rebuild's moved keyframes"));
    x.ms = i.get<double>("a rebuild's time");
    return x;
  });
  const int64_t last_start = version >= 2 ? r.get<int64_t>("the last rebuild's start [us]") : -1;
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the mapping's state");
  if (core_.occupancy()) {
    core_.occupancy()->restoreRebuilds(std::move(reports));
    core_.occupancy()->restoreLastStart(last_start);
  }
}

void MappingNode::afterResume() {
  catch_up_.open(last_id_);
  resumed_from_utime_ = last_utime_;
  if (lost_on_resume_ > 0)
    warn(std::to_string(lost_on_resume_) + " journaled keyframe(s) had no cloud on disk and are not in the map (" +
         lost_first_ + ")");
  GCSLAM_INFO("mapping", "resumed with " << core_.store().size() << " keyframes (the newest " << last_id_
                                         << "), the OctoMap cast again");
}

void MappingNode::noteRebuild(const std::optional<RebuildReport>& r) {
  if (!r) return;
  // A rebuild freed its scratch trees (up to hundreds of MB of small nodes): back to the system.
  ::malloc_trim(0);
  ++rebuilds_;
  last_rebuild_ms_ = r->ms;
  max_rebuild_ms_ = std::max(max_rebuild_ms_, r->ms);
}

const MappingNode::MapFigures& MappingNode::mapFigures() const {
  const OccupancyMap* map = core_.occupancy();
  if (!map) return map_figures_;
  // Each figure is a walk of the whole tree (about 0.5 s at 10 M leaves): a live node takes them
  // again only once ten times their cost has passed, so that its 1 Hz status spends at most a
  // tenth of its time on them. gcslam run reports at the end only: always fresh.
  if (options().execution == Execution::Background && !map_figures_pace_.due()) return map_figures_;
  const auto start = std::chrono::steady_clock::now();
  map_figures_.leaves = static_cast<double>(map->tree().getNumLeafNodes());
  map_figures_.memory_mb = static_cast<double>(map->tree().memoryUsage()) / (1024.0 * 1024.0);
  map_figures_pace_.done(start);
  return map_figures_;
}

void MappingNode::publishMap(int64_t utime) {
  const OccupancyMap* map = core_.occupancy();
  if (!map) return;
  const auto start = std::chrono::steady_clock::now();
  OctomapBinary m;
  m.utime = utime;
  m.resolution_m = map->tree().getResolution();
  map->metricBounds(&m.min_xyz, &m.max_xyz);
  m.data = map->binary();
  publish(ch_.octomap, lcm::toLcm(m));
  ++published_;
  publish_pending_ = false;
  publish_pace_.done(start);
}

void MappingNode::finish() {
  drainCheckpoint();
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
  std::vector<std::pair<std::string, double>> v = {
          {"keyframes", static_cast<double>(core_.store().size())},
          {"keyframes_spilled", static_cast<double>(core_.store().spilled())},
          {"store_memory_mb", static_cast<double>(core_.store().bytesInMemory()) / (1024.0 * 1024.0)},
          {"octomap_leaves", mapFigures().leaves},
          {"octomap_memory_mb", mapFigures().memory_mb},
          {"octomap_published", static_cast<double>(published_)},
          {"rebuilds", static_cast<double>(rebuilds_)},
          {"keyframes_missed", static_cast<double>(missed_)}};
  if (const OccupancyMap* map = core_.occupancy()) {
    // Corrections held back by octomap.rebuild_period_s (message time: the same in every run).
    v.emplace_back("rebuilds_held", static_cast<double>(map->rebuildsHeld()));
    v.emplace_back("rebuild_waiting_keyframes", static_cast<double>(map->waitingKeyframes()));
    v.emplace_back("rebuild_behind_s", map->heldSinceUtime() < 0 ? 0.0 : 1e-6 * (last_utime_ - map->heldSinceUtime()));
  }
  if (reportsResume()) v.emplace_back("resume_lost_keyframes", static_cast<double>(lost_on_resume_));
  if (liveCheckpoint()) {
    v.emplace_back("keyframes_repeated", static_cast<double>(catch_up_.repeated()));
    v.emplace_back("keyframe_gaps", static_cast<double>(catch_up_.gaps()));
  }
  // Times only live: gcslam run's status.json must not depend on the machine (they are in
  // mapping_timing.csv and octomap_rebuilds.csv).
  if (options().execution == Execution::Background) {
    v.emplace_back("rebuild_last_ms", last_rebuild_ms_);
    v.emplace_back("rebuild_max_ms", max_rebuild_ms_);
    v.emplace_back("insert_last_ms", last_insert_ms_);
    v.emplace_back("publish_last_ms", 1000 * publish_pace_.cost_s);
    v.emplace_back("octomap_publishes_deferred", static_cast<double>(publish_deferred_));
    if (core_.occupancy()) v.emplace_back("rebuild_late_on_worker", static_cast<double>(core_.occupancy()->lateCastOnWorker()));
  }
  return v;
}

MapServerNode::MapServerNode(::lcm::LCM& lcm, const Params& p, const std::string& map_dir, const lcm::Channels& ch,
                             const lcm::NodeOptions& o)
    : Node(lcm, "mapping", o), p_(p), map_file_((std::filesystem::path(map_dir) / "map.bt").string()), ch_(ch) {
  if (!std::filesystem::exists(map_file_))
    throw std::runtime_error("--map " + map_dir + ": no map.bt (the saved run had no mapping module)");
  // Read whole and parsed once: a damaged file is refused here, not served. The parsed tree is
  // about a hundred times its file (a 3 MB park map: 300 MB of nodes) and only needed for this
  // check and the bounds; its memory goes back to the system afterwards.
  map_.data = readFile(map_file_);
  {
    std::istringstream in(map_.data);
    octomap::OcTree tree(0.1);
    if (!tree.readBinary(in) || tree.size() == 0)
      throw std::runtime_error(map_file_ + ": not a binary OctoMap (octomap::OcTree::readBinary failed)");
    map_.resolution_m = tree.getResolution();
    double x0, y0, z0, x1, y1, z1;
    tree.getMetricMin(x0, y0, z0);
    tree.getMetricMax(x1, y1, z1);
    map_.min_xyz = {x0, y0, z0};
    map_.max_xyz = {x1, y1, z1};
    leaves_ = tree.getNumLeafNodes();
  }
  ::malloc_trim(0);
  GCSLAM_INFO("mapping", "localising: serving " << map_file_ << " (" << leaves_ << " leaves, " << map_.resolution_m
                                                << " m) on " << ch.octomap << "; no new map is made");
  subscribe<gcslam::keyframe_t>(
      ch.keyframe, [this](const Keyframe& k) { ++keyframes_seen_, newest_utime_ = std::max(newest_utime_, k.utime); },
      [](const gcslam::keyframe_t& m) { return lcm::fromLcm(m, lcm::KeyframeCloud::Skip); });
  subscribe<gcslam::path_t>(ch.path, [this](const KeyframePath& path) {
    newest_utime_ = std::max(newest_utime_, path.utime);
    if (p_.publish_period_s <= 0) return;
    if (last_published_utime_ < 0 || path.utime - last_published_utime_ >= static_cast<int64_t>(p_.publish_period_s * 1e6))
      serve(path.utime);
  });
}

void MapServerNode::serve(int64_t utime) {
  map_.utime = utime;
  publish(ch_.octomap, lcm::toLcm(map_));
  last_published_utime_ = utime;
  ++published_;
}

void MapServerNode::finish() {
  if (p_.publish_period_s > 0 && newest_utime_ > 0) serve(newest_utime_);
  GCSLAM_INFO("mapping", "localising: the map is " << map_file_ << ", unchanged; it was served " << published_
                                                   << " times");
}

std::vector<std::pair<std::string, double>> MapServerNode::statusValues() const {
  return {{"serving_saved_map", 1.0},
          {"octomap_leaves", static_cast<double>(leaves_)},
          {"octomap_published", static_cast<double>(published_)},
          {"keyframes_seen", static_cast<double>(keyframes_seen_)}};
}

std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o) {
  const Params p = Params::fromYaml(sc.config.section("mapping"));
  // Localising in a saved map: that map is served as it is. Extending it, the session's own map is
  // built (in the map's frame once placed) and joined to the saved one at the end (gcslam merge).
  if (!sc.runtime.map.empty() && sc.runtime.map_mode == "localise") return std::make_unique<MapServerNode>(lcm, p, sc.runtime.map, sc.channels, o);
  return std::make_unique<MappingNode>(lcm, p, sc.channels, o);
}

}  // namespace gcslam::mapping
