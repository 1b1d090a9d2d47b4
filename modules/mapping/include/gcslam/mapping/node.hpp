#pragma once
// The mapping module's LCM node: GCSLAM_KEYFRAME and GCSLAM_PATH in; GCSLAM_OCTOMAP out at
// `publish_period_s` of message time, each message the whole map (see README, "GCSLAM_OCTOMAP").
// At the end it writes the maps into gcslam run's folder (or `mapping.out_dir`). With a
// checkpoint (a live module started with --out) every keyframe's cloud is written to the store
// at once and a journal holds each keyframe's poses and the newest correction: a restarted
// mapping adopts the clouds and casts them again where they were (docs/DECISIONS.md 78).
#include <chrono>
#include <memory>
#include <string>

#include "gcslam/lcm/catch_up.hpp"
#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/mapping/mapper.hpp"

namespace gcslam::mapping {

class MappingNode : public lcm::Node {
 public:
  MappingNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o);
  ~MappingNode() override;
  void finish() override;
  std::vector<std::pair<std::string, double>> statusValues() const override;
  bool keepsJournal() const override { return checkpointing(); }
  void replayRecord(const checkpoint::Record& r) override;
  void afterResume() override;
  /// gcslam run's cut only (a live mapping writes no snapshot): its counters and the rebuilds so
  /// far, so that a resumed run's status.json and octomap_rebuilds.csv count the whole run, and
  /// (version 2) the rebuilds' clock: when the last one started, and what waits since when.
  uint32_t stateVersion() const override { return 2; }
  std::string saveState() const override;
  void loadState(const std::string& state, uint32_t version, const std::string& file) override;
  /// The newest keyframe restored: the odometry publishes again those after it.
  std::optional<int64_t> resumedFromUtime() const override { return resumed_from_utime_; }

 private:
  /// Journal records: a keyframe (id, time, T_odom_body, the pose it was cast at) and a new
  /// correction T_map_odom.
  enum Record : uint8_t { kKeyframe = kOwnRecords, kMapFromOdom };
  void addKeyframe(const Keyframe& k);
  void publishMap(int64_t utime);
  /// A live node publishes a due map only once kShare times the last one's cost has passed
  /// since it (a tenth of its time at most, however large the map); until then it is pending,
  /// and a later one due meanwhile supersedes it (counted). gcslam run: always.
  bool publishAffordable() const;
  void noteRebuild(const std::optional<RebuildReport>& r);
  /// Work a live node repeats only once kShare times its last cost has passed since it ended:
  /// the whole-tree walks of the status's OctoMap figures and the whole-map publish.
  struct Paced {
    static constexpr double kShare = 10.0;
    double cost_s = 0;  ///< [s] the last time
    std::chrono::steady_clock::time_point ended{};
    bool once = false;
    bool due() const {
      return !once || std::chrono::duration<double>(std::chrono::steady_clock::now() - ended).count() >= kShare * cost_s;
    }
    void done(std::chrono::steady_clock::time_point start) {
      ended = std::chrono::steady_clock::now();
      cost_s = std::chrono::duration<double>(ended - start).count();
      once = true;
    }
  };
  /// The status's OctoMap figures (leaves, memory), taken again live only when due (mapFigures).
  struct MapFigures {
    double leaves = 0, memory_mb = 0;
  };
  const MapFigures& mapFigures() const;
  mutable MapFigures map_figures_;
  mutable Paced map_figures_pace_;
  Mapper core_;
  lcm::Channels ch_;
  int64_t last_id_ = -1, last_utime_ = 0;  ///< newest keyframe stored
  int64_t published_ = 0, rebuilds_ = 0;
  double last_rebuild_ms_ = 0, max_rebuild_ms_ = 0, last_insert_ms_ = 0;
  bool publish_pending_ = false;
  int64_t publish_deferred_ = 0;
  Paced publish_pace_;
  int64_t missed_ = 0;  ///< keyframe ids that never arrived
  bool write_through_ = false;
  int64_t resumed_from_utime_ = 0;  ///< [us] the newest keyframe restored
  lcm::CatchUp<Keyframe> catch_up_;
  int64_t lost_on_resume_ = 0;  ///< journaled keyframes whose cloud the crash kept off the disk
  std::string lost_first_;      ///< the first of them, for the log
};

/// The mapping module of a session localising in a saved map (`--map DIR`, localise): the map is
/// fixed, so nothing is cast or kept. DIR/map.bt is read once and served on GCSLAM_OCTOMAP every
/// `publish_period_s` of message time (the session's paths give the time), so a planner that
/// planned on the saved map keeps its frame. Memory: the map's bytes, nothing per keyframe.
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

/// The node with the config's `mapping` section (gcslam run's registry and gcslam-mapping).
std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o);

}  // namespace gcslam::mapping
