#pragma once
// The odometry's LCM node: GCSLAM_LIDAR, GCSLAM_IMU, GCSLAM_WHEEL in; GCSLAM_ODOMETRY every
// scan and GCSLAM_KEYFRAME out. Its checkpoint (decision 78): the whole core state after every
// keyframe (odometry.snap: pose, velocity, biases, buffers, the keyframe id counter and the
// local map's keyframe ids) and each keyframe's features in odometry_features/ (written once,
// removed when no saved state needs them); live, each keyframe message too, in
// odometry_keyframes/ (the newest 32 kept: published again to a module that resumes, also
// after this process restarted with it).
#include <chrono>
#include <deque>
#include <memory>
#include <set>

#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/odometry/odometry.hpp"

namespace gcslam::odometry {

class OdometryNode : public lcm::Node {
 public:
  OdometryNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o);
  /// Processes scans still waiting for IMU data (end of an offline run).
  void finish() override;
  std::vector<std::pair<std::string, double>> statusValues() const override;
  void cutCommitted() override;
  void discardCheckpoint() override;

  /// The file of keyframe `id`'s local map features in the checkpoint folder `dir`.
  static std::filesystem::path featureFile(const std::filesystem::path& dir, int64_t id);
  /// The file of keyframe `id`'s message as published (a live checkpoint's recent keyframes).
  static std::filesystem::path keyframeFile(const std::filesystem::path& dir, int64_t id);

 protected:
  uint32_t stateVersion() const override { return 1; }
  std::string saveState() const override;
  void loadState(const std::string& state, uint32_t version, const std::string& file) override;
  void afterResume() override;

 private:
  template <class Call>
  void process(Call&& call);
  void publishAll(const std::vector<Result>& results);
  /// The newest keyframe's features to their file, then the state (when no scan is pending).
  void checkpointKeyframe();
  /// Removes feature files of keyframes older than `oldest` (the oldest a saved state needs).
  void removeFeaturesBefore(int64_t oldest, checkpoint::Writer& writer);
  LocalMapFrame readFrame(int64_t id) const;
  /// A local map frame's features to their checkpoint file.
  void writeFrame(const LocalMapFrame& f);
  /// Keeps a published keyframe among the recent ones (the oldest beyond the bound let go).
  void hold(gcslam::keyframe_t msg);
  /// The recent keyframes from their files, those before the restored state.
  void restoreRecent();
  /// A module that resumed says on GCSLAM_STATUS from when (resume_utime): the keyframes it
  /// missed while it was down, still held here, are published again (once per resume).
  void catchUp(const ModuleStatus& s);

  Odometry core_;
  lcm::Channels ch_;
  bool state_due_ = false;       ///< a keyframe since the last saved state
  int64_t features_from_ = 0;    ///< feature files of ids below this are gone
  int64_t resumed_keyframes_ = -1;  ///< the next keyframe id at the resume (-1: not resumed)
  double bridged_gap_s_ = 0;     ///< [s] the gap the first scan after the resume bridged
  std::deque<gcslam::keyframe_t> recent_;  ///< the newest keyframes published (live, with a checkpoint)
  size_t recent_bytes_ = 0;
  std::set<std::pair<std::string, int64_t>> caught_up_;  ///< (module, resume_utime) served
  int64_t republished_ = 0, catch_up_short_ = 0;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
};

/// The node with the config's `odometry` section (gcslam run's registry and gcslam-odometry).
std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o);

}  // namespace gcslam::odometry
