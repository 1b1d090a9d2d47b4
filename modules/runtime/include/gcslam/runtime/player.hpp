#pragma once
// Publishing an input onto LCM in real time, at N times real time, or as fast as possible.
#include <lcm/lcm-cpp.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "gcslam/common/validate.hpp"

#include "gcslam/lcm/stack_config.hpp"

namespace gcslam::runtime {

struct PlayerOptions {
  std::string input;        ///< rawlog, LCM log, KITTI drive or sim:<scenario>
  double speed = 1.0;       ///< 1 = real time, 2 = twice as fast, 0 = as fast as possible
  double start_s = 0.0;     ///< [s] skip this much of the input from its first message
  /// [us] skip every message stamped before this (gcslam launch --resume: where the modules'
  /// checkpoints leave off); 0: none
  int64_t start_utime = 0;
  double duration_s = 0;    ///< [s] stop after this much input time; 0 = all
  bool progress = true;
  /// Called after each publish (in-process use: memq:// delivers only when handled).
  std::function<void()> after_publish;
};

struct PlayerSummary {
  int64_t messages = 0, scans = 0, bytes = 0, skipped = 0;
  std::map<std::string, int64_t> by_channel;  ///< messages published per channel
  double wall_s = 0;  ///< [s]
  std::vector<InputDamage> damage;  ///< where the input was damaged (empty: intact)
  std::map<std::string, int64_t> rejected;  ///< records dropped by validation, by reason
};

/// Stops early (returning what was done) when `stop` (asked between messages) says so.
PlayerSummary play(::lcm::LCM& lcm, const PlayerOptions& o, const lcm::StackConfig& stack,
                   const std::function<bool()>& stop = {});

}  // namespace gcslam::runtime
