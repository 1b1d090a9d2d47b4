#pragma once
// The odometry's LCM node: GCSLAM_LIDAR, GCSLAM_IMU, GCSLAM_WHEEL in; GCSLAM_ODOMETRY every
// scan and GCSLAM_KEYFRAME out.
#include <memory>

#include "gcslam/common/node.hpp"
#include "gcslam/odometry/odometry.hpp"
#include "gcslam/runtime/params.hpp"

namespace gcslam::odometry {

class OdometryNode : public Node {
 public:
  OdometryNode(lcm::LCM& lcm, const Params& p, const runtime::Channels& ch, const NodeOptions& o);
  /// Processes scans still waiting for IMU data (end of an offline run).
  void finish() override;

 private:
  void publishAll(const std::vector<Result>& results);
  Odometry core_;
  runtime::Channels ch_;
};

}  // namespace gcslam::odometry
