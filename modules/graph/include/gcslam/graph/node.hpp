#pragma once
// The pose graph's LCM node: GCSLAM_KEYFRAME, GCSLAM_ODOMETRY, GCSLAM_GRAVITY, GCSLAM_GPS,
// GCSLAM_LOOP in; GCSLAM_PATH after every update and GCSLAM_POSE for every odometry message
// out; the tilt offset and the factor counters in its GCSLAM_STATUS. Its checkpoint (decision
// 78): a journal of every input (graph.journal), replayed by a restarted graph.
#include <memory>

#include "gcslam/lcm/catch_up.hpp"
#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/graph/backend.hpp"

namespace gcslam::graph {

class GraphNode : public lcm::Node {
 public:
  GraphNode(::lcm::LCM& lcm, const Params& p, const lcm::Channels& ch, const lcm::NodeOptions& o);
  /// The queued factors in, the whole graph solved, the final path published.
  void finish() override;
  std::vector<std::pair<std::string, double>> statusValues() const override;
  /// `--map`: the session starts in its own frame and is moved into the map's by its matches.
  void localiseInMap() { core_.graph().localiseInMap(); }

 protected:
  void afterResume() override;
  bool keepsJournal() const override;
  void replayRecord(const checkpoint::Record& r) override;
  /// The newest keyframe restored: the odometry publishes again those after it.
  std::optional<int64_t> resumedFromUtime() const override { return resumed_from_utime_; }

 private:
  enum Record : uint8_t { kKeyframe = kOwnRecords };  ///< a keyframe as added (without its cloud)
  void journalKeyframe(const Keyframe& k);
  void addKeyframe(const Keyframe& k);
  /// Held keyframes whose wait ran out (lcm::CatchUp), added now.
  void releaseHeld();
  void publishPath(int64_t utime);
  void report(const UpdateResult& r);
  Backend core_;
  lcm::Channels ch_;
  lcm::CatchUp<Keyframe> catch_up_;
  int64_t resumed_from_utime_ = 0;  ///< [us] the newest keyframe restored
};

/// The node with the config's `graph` section (gcslam run's registry and gcslam-graph).
std::unique_ptr<lcm::Node> makeNode(::lcm::LCM& lcm, const lcm::StackConfig& sc, const lcm::NodeOptions& o);

}  // namespace gcslam::graph
