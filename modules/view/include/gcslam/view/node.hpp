#pragma once
// The viewer's LCM side: subscribes to the stack's output channels (and the scan and GPS
// inputs), checks and decodes each message as every node does, and hands it to the assembler.
// It never publishes: the viewer has no status period, and nothing a page sends reaches LCM.
#include <atomic>
#include <filesystem>
#include <functional>

#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"
#include "gcslam/view/assembler.hpp"

namespace gcslam::view {

class ViewNode : public lcm::Node {
 public:
  /// `scan_points`: a scan's points copied out of its message, at most (the scene's budget).
  ViewNode(::lcm::LCM& lcm, const lcm::Channels& ch, Assembler& assembler, size_t scan_points = SceneParams{}.scan_points);
};

struct ReplayProgress {
  uint64_t events = 0, bytes = 0, size = 0;
  int64_t first_utime = 0, last_utime = 0;  ///< [us] logger stamps of the events read
};

/// Reads an LCM log and publishes its events on `lcm` (a memq:// the node listens to), paced
/// by the logger's stamps divided by `speed` (0: as fast as it can), until the end or `stop`.
/// Damage is skipped as the bounded reader does; `progress` is called about once a second.
ReplayProgress replayLog(const std::filesystem::path& log, ::lcm::LCM& lcm, double speed, uint64_t max_event_bytes,
                         const std::atomic<bool>& stop, const std::function<void(const ReplayProgress&)>& progress = {});

}  // namespace gcslam::view
