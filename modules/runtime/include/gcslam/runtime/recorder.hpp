#pragma once
// What the modules publish, collected for a run's outputs: gcslam run's and gcslam launch's
// trajectory.tum, pose.tum, odometry.tum, gps.csv and status.json's modules section.
#include <nlohmann/json_fwd.hpp>

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "gcslam/common/messages.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"

namespace gcslam::runtime {

class Recorder : public lcm::Node {
 public:
  /// `self`: the name this recorder's own status would carry, whose messages it does not keep.
  Recorder(::lcm::LCM& lcm, const lcm::Channels& ch, const std::string& self = "runner");
  /// The best trajectory available: the optimised path, else corrected poses, else odometry.
  std::pair<std::string, const std::vector<StampedPose>*> trajectory() const;
  const std::map<std::string, ModuleStatus>& statuses() const { return status_; }
  /// Every corrected pose (GCSLAM_POSE), at the odometry's rate.
  const std::vector<StampedPose>& poses() const { return poses_; }
  /// Every GCSLAM_ODOMETRY pose, the LiDAR-inertial odometry's own (frame odom).
  const std::vector<StampedPose>& odometry() const { return odometry_; }
  /// The GPS fixes the modules were given (after the input's validation).
  const std::vector<GpsFix>& gps() const { return gps_; }
  /// What an earlier process of the same run recorded (gcslam launch --resume): kept, and a
  /// pose no newer than the last one held is not added again.
  void preload(std::vector<StampedPose> odometry, std::vector<StampedPose> poses);
  /// Messages of any kind received since construction (a cheap "something changed").
  int64_t received() const { return received_; }
  /// Everything it holds, for gcslam run's cut; restore() takes it back (throws
  /// std::runtime_error naming `name` and the byte).
  std::string save() const;
  void restore(const std::string& bytes, const std::string& name);

 private:
  std::vector<StampedPose> odometry_, poses_, path_;
  std::vector<GpsFix> gps_;
  std::map<std::string, ModuleStatus> status_;
  std::string self_;
  int64_t received_ = 0;
};

/// status.json's "modules": per module of `modules` that reported, its counters, health, last
/// message and own figures (a figure not known yet is null).
nlohmann::ordered_json modulesJson(const std::vector<std::string>& modules, const Recorder& recorder);

}  // namespace gcslam::runtime
