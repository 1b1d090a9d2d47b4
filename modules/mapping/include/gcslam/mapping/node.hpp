#pragma once
// The mapping module's LCM node: GCSLAM_KEYFRAME and GCSLAM_PATH in; GCSLAM_OCTOMAP out at
// `publish_period_s` of message time, each message the whole map (see README, "GCSLAM_OCTOMAP").
// At the end it writes the maps into gcslam run's folder (or `mapping.out_dir`).
#include <memory>

#include "gcslam/common/node.hpp"
#include "gcslam/common/stack_config.hpp"
#include "gcslam/mapping/mapper.hpp"

namespace gcslam::mapping {

class MappingNode : public Node {
 public:
  MappingNode(lcm::LCM& lcm, const Params& p, const Channels& ch, const NodeOptions& o);
  void finish() override;
  std::vector<std::pair<std::string, double>> statusValues() const override;

 private:
  void publishMap(int64_t utime);
  void noteRebuild(const std::optional<RebuildReport>& r);
  Mapper core_;
  Channels ch_;
  bool deterministic_;
  int64_t last_id_ = -1, last_utime_ = 0;  ///< newest keyframe stored
  int64_t published_ = 0, rebuilds_ = 0;
  double last_rebuild_ms_ = 0, max_rebuild_ms_ = 0, last_insert_ms_ = 0;
};

/// The node with the config's `mapping` section (gcslam run's registry and gcslam-mapping).
std::unique_ptr<Node> makeNode(lcm::LCM& lcm, const StackConfig& sc, const NodeOptions& o);

}  // namespace gcslam::mapping
