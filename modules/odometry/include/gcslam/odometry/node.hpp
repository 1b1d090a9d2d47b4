#pragma once
// The odometry's LCM node: GCSLAM_LIDAR, GCSLAM_IMU, GCSLAM_WHEEL in; GCSLAM_ODOMETRY every
// scan and GCSLAM_KEYFRAME out.
#include <memory>

#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/odometry/odometry.hpp"

namespace gcslam::odometry {

class OdometryNode : public lcm::Node {
 public:
  OdometryNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o);
  /// Processes scans still waiting for IMU data (end of an offline run).
  void finish() override;

 private:
  void publishAll(const std::vector<Result>& results);
  Odometry core_;
  lcm::Channels ch_;
};

/// The node with the config's `odometry` section (gcslam run's registry and gcslam-odometry).
std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o);

}  // namespace gcslam::odometry
