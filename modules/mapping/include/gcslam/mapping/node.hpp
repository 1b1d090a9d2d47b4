#pragma once
// The mapping module's LCM node: GCSLAM_KEYFRAME and GCSLAM_PATH in; GCSLAM_OCTOMAP out at
// `publish_period_s` of message time, each message the whole map (see README, "GCSLAM_OCTOMAP").
// At the end it writes the maps into gcslam run's folder (or `mapping.out_dir`).
#include <memory>

#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/mapping/mapper.hpp"

namespace gcslam::mapping {

class MappingNode : public lcm::Node {
 public:
  MappingNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o);
  void finish() override;
  std::vector<std::pair<std::string, double>> statusValues() const override;

 private:
  void publishMap(int64_t utime);
  void noteRebuild(const std::optional<RebuildReport>& r);
  Mapper core_;
  lcm::Channels ch_;
  int64_t last_id_ = -1, last_utime_ = 0;  ///< newest keyframe stored
  int64_t published_ = 0, rebuilds_ = 0;
  double last_rebuild_ms_ = 0, max_rebuild_ms_ = 0, last_insert_ms_ = 0;
};

/// The node with the config's `mapping` section (gcslam run's registry and gcslam-mapping).
std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o);

}  // namespace gcslam::mapping
