#pragma once
// A stream of sensor events in timestamp order: rawlogs, datasets, bags and the simulator all
// look like this to the runner and the player.
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam::io {

class EventSource {
 public:
  virtual ~EventSource() = default;
  /// The next event, or nullopt at the end. Throws std::runtime_error naming the file and the
  /// record on corrupt input (events already returned stay valid).
  virtual std::optional<SensorEvent> next() = 0;
  /// Fraction of the input consumed, in [0, 1]; negative if unknown.
  virtual double progress() const = 0;
  /// Total number of LiDAR scans, if known (for progress and ETA); -1 otherwise.
  virtual int64_t totalScans() const { return -1; }
  /// One line describing the source, e.g. "rawlog foo.rawlog".
  virtual std::string describe() const = 0;
  /// The ground truth (T_world_body) of this input, if it has one: the simulator's, or a
  /// dataset's reference trajectory (KITTI: the OXTS).
  virtual std::optional<std::vector<StampedPose>> groundTruth() const { return std::nullopt; }
  /// Other truths of the input, by name with the unit as the suffix (the simulator's sensor
  /// errors), for comparing with what the stack estimates; empty if none.
  virtual std::map<std::string, double> truth() const { return {}; }
};

}  // namespace gcslam::io
