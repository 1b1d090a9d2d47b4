#pragma once
// A stream of sensor events in timestamp order: rawlogs, datasets, bags and the simulator all
// look like this to the runner and the player.
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"
#include "gcslam/common/validate.hpp"

namespace gcslam::io {

/// Thrown by next() when the input is damaged beyond what the reader can step over (a truncated
/// or corrupt rawlog record, a cut-off bag): the events returned before stay valid, and the run
/// ends "partial" with what it read.
struct DamagedInput : std::runtime_error {
  explicit DamagedInput(InputDamage d) : std::runtime_error(d.describe()), damage(std::move(d)) {}
  InputDamage damage;
};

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
  /// Damage the source stepped over (a scan file it could not read), in input order.
  virtual std::vector<InputDamage> damage() const { return {}; }
  /// Records the source skipped because the stack does not use them, by MRPT class or message
  /// type name (a rawlog's 2D laser scans), for status.json.
  virtual std::map<std::string, int64_t> unused() const { return {}; }
  /// Other truths of the input, by name with the unit as the suffix (the simulator's sensor
  /// errors), for comparing with what the stack estimates; empty if none.
  virtual std::map<std::string, double> truth() const { return {}; }
};

}  // namespace gcslam::io
