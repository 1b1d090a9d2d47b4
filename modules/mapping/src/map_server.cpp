#include "gcslam/mapping/map_server.hpp"

#include <octomap/OcTree.h>

#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/fs.hpp"

namespace gcslam::mapping {

MapServerNode::MapServerNode(::lcm::LCM& lcm, const Params& p, const std::string& map_dir, const lcm::Channels& ch,
                             const lcm::NodeOptions& o)
    : Node(lcm, "mapping", o), p_(p), map_file_((std::filesystem::path(map_dir) / "map.bt").string()), ch_(ch) {
  if (!std::filesystem::exists(map_file_))
    throw std::runtime_error("--map " + map_dir + ": no map.bt (the saved run had no mapping module)");
  // Read whole and parsed once: a damaged file is refused here, not served.
  map_.data = readFile(map_file_);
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

}  // namespace gcslam::mapping
