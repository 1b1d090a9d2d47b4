#pragma once
// The mapping module of a session localising in a saved map (`--map DIR`, localise): the map is
// fixed, so nothing is cast or kept. DIR/map.bt is read once and served on GCSLAM_OCTOMAP every
// `publish_period_s` of message time (the session's paths give the time), so a planner that
// planned on the saved map keeps its frame. Memory: the map's bytes, nothing per keyframe.
#include <string>

#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/mapping/mapper.hpp"

namespace gcslam::mapping {

class MapServerNode : public lcm::Node {
 public:
  /// Throws std::runtime_error naming DIR/map.bt if it is missing or not an OctoMap.
  MapServerNode(::lcm::LCM& lcm, const Params& p, const std::string& map_dir, const lcm::Channels& ch,
                const lcm::NodeOptions& o);
  void finish() override;
  std::vector<std::pair<std::string, double>> statusValues() const override;

 private:
  void serve(int64_t utime);
  Params p_;
  std::string map_file_;
  OctomapBinary map_;
  size_t leaves_ = 0;
  lcm::Channels ch_;
  int64_t last_published_utime_ = -1, newest_utime_ = 0, published_ = 0, keyframes_seen_ = 0;
};

}  // namespace gcslam::mapping
