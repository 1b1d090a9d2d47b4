#pragma once
// `gcslam run`: every configured module's node on one memq:// LCM, the input fed in timestamp
// order, the queue drained after each message. Same input and config, same output, bit for bit.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "gcslam/common/validate.hpp"

namespace gcslam::runtime {

struct RunOptions {
  std::filesystem::path config;          ///< YAML config (required)
  std::string input;                     ///< rawlog, LCM log, KITTI drive folder or sim:<scenario>
  std::filesystem::path out_dir;         ///< created if missing
  std::vector<std::string> overrides;    ///< --set key=value, applied in order
  std::vector<std::string> modules;      ///< --modules (empty: the config's list)
  bool modules_given = false;            ///< true if --modules was passed (even empty)
  bool progress = true;
  std::filesystem::path gt;              ///< ground truth (TUM or KITTI): metrics.json + plots
  std::filesystem::path record;          ///< every message of the run into this LCM log
  std::string record_channels = ".*";    ///< which channels (LCM's regex)
  /// Asked between input messages: true stops reading; what is in flight is finished and every
  /// output written, marked incomplete (`stop_reason` says why). Empty: never.
  std::function<bool()> stop;
  std::function<std::string()> stop_reason;
};

struct RunSummary {
  int64_t messages_in = 0;     ///< input messages published
  int64_t scans = 0;
  int64_t trajectory_poses = 0;
  std::string trajectory_source;  ///< "path", "pose", "odometry" or "" (none)
  bool metrics_written = false;
  bool gt_written = false;  ///< gt.tum: the input's own ground truth
  bool pose_file_written = false;  ///< pose.tum: every corrected pose, beside the keyframe path
  bool odometry_file_written = false;  ///< odometry.tum: the odometry's own poses, beside a corrected trajectory
  bool gps_file_written = false;       ///< gps.csv: the GPS fixes
  int64_t recorded = -1;           ///< messages written to --record's log (-1: none asked)
  /// Where the input was damaged (empty: intact); the outputs hold what came before.
  std::vector<InputDamage> damage;
  /// Why the run stopped before the end of its input (empty: it read it all).
  std::string stopped;
  bool complete() const { return damage.empty() && stopped.empty(); }
};

/// Throws config::ConfigError or std::runtime_error with a message for the user. Writes every
/// output atomically; outputs of a run that throws are not written. timing.csv and
/// resources.json measure this machine and differ between runs; every other output is
/// identical for the same input and config. A run asked to stop (RunOptions::stop) writes its
/// outputs from what it read, status.json's `complete` false and `stopped` saying why.
RunSummary runOffline(const RunOptions& o);

}  // namespace gcslam::runtime
