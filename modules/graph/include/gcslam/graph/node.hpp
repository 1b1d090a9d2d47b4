#pragma once
// The pose graph's LCM node: GCSLAM_KEYFRAME, GCSLAM_ODOMETRY, GCSLAM_GRAVITY, GCSLAM_GPS,
// GCSLAM_LOOP in; GCSLAM_PATH after every update and GCSLAM_POSE for every odometry message
// out; the tilt offset and the factor counters in its GCSLAM_STATUS.
#include <memory>

#include "gcslam/common/node.hpp"
#include "gcslam/common/stack_config.hpp"
#include "gcslam/graph/backend.hpp"

namespace gcslam::graph {

class GraphNode : public Node {
 public:
  GraphNode(lcm::LCM& lcm, const Params& p, const Channels& ch, const NodeOptions& o);
  /// The queued factors in, the whole graph solved, the final path published.
  void finish() override;
  std::vector<std::pair<std::string, double>> statusValues() const override;

 private:
  void publishPath(int64_t utime);
  void report(const UpdateResult& r);
  Backend core_;
  Channels ch_;
};

/// The node with the config's `graph` section (gcslam run's registry and gcslam-graph).
std::unique_ptr<Node> makeNode(lcm::LCM& lcm, const StackConfig& sc, const NodeOptions& o);

}  // namespace gcslam::graph
