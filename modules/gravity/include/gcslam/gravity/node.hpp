#pragma once
// The gravity extractor's LCM node: GCSLAM_IMU, GCSLAM_ODOMETRY, GCSLAM_KEYFRAME in;
// GCSLAM_GRAVITY (one per keyframe whose window gave a measurement) out. Its checkpoint
// (decision 78): the extractor's state after every keyframe it measured (gravity.snap: the gyro
// bias, the queued keyframes, the odometry poses; the IMU buffer only in gcslam run's cuts).
#include <memory>

#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/gravity/gravity.hpp"

namespace gcslam::gravity {

class GravityNode : public lcm::Node {
 public:
  GravityNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o);
  /// Measures the keyframes still waiting for data (end of an offline run).
  void finish() override;

 protected:
  uint32_t stateVersion() const override { return 1; }
  std::string saveState() const override;
  void loadState(const std::string& state, uint32_t version, const std::string& file) override;

 private:
  void publishAll(const Output& out);
  Extractor core_;
  lcm::Channels ch_;
};

/// The node with the config's `gravity` section (gcslam run's registry and gcslam-gravity).
std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o);

}  // namespace gcslam::gravity
