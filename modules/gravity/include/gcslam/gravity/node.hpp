#pragma once
// The gravity extractor's LCM node: GCSLAM_IMU, GCSLAM_ODOMETRY, GCSLAM_KEYFRAME in;
// GCSLAM_GRAVITY (one per keyframe whose window gave a measurement) out.
#include <memory>

#include "gcslam/common/node.hpp"
#include "gcslam/common/stack_config.hpp"
#include "gcslam/gravity/gravity.hpp"

namespace gcslam::gravity {

class GravityNode : public Node {
 public:
  GravityNode(lcm::LCM& lcm, const Params& p, const Channels& ch, const NodeOptions& o);
  /// Measures the keyframes still waiting for data (end of an offline run).
  void finish() override;

 private:
  void publishAll(const Output& out);
  Extractor core_;
  Channels ch_;
  int64_t rejected_ = 0;
};

/// The node with the config's `gravity` section (gcslam run's registry and gcslam-gravity).
std::unique_ptr<Node> makeNode(lcm::LCM& lcm, const StackConfig& sc, const NodeOptions& o);

}  // namespace gcslam::gravity
