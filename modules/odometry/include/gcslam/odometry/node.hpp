#pragma once
// The odometry's LCM node: GCSLAM_LIDAR, GCSLAM_IMU, GCSLAM_WHEEL in; GCSLAM_ODOMETRY every
// scan and GCSLAM_KEYFRAME out.
#include <memory>

#include "gcslam/common/node.hpp"
#include "gcslam/common/stack_config.hpp"
#include "gcslam/odometry/odometry.hpp"

namespace gcslam::odometry {

class OdometryNode : public Node {
 public:
  OdometryNode(lcm::LCM& lcm, const Params& p, const Channels& ch, const NodeOptions& o);
  /// Processes scans still waiting for IMU data (end of an offline run).
  void finish() override;

 private:
  void publishAll(const std::vector<Result>& results);
  Odometry core_;
  Channels ch_;
};

/// The node with the config's `odometry` section (gcslam run's registry and gcslam-odometry).
std::unique_ptr<Node> makeNode(lcm::LCM& lcm, const StackConfig& sc, const NodeOptions& o);

}  // namespace gcslam::odometry
