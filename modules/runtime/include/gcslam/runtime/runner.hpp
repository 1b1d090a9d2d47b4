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
  /// Checkpoints (docs/DECISIONS.md 79): every `checkpoint_period_s` of wall time, before a
  /// scan, and when the run is stopped, a cut of every module's state and the run's own into
  /// OUT/checkpoint (removed when the run ends with its whole input read).
  bool checkpoint = true;
  double checkpoint_period_s = 2.0;  ///< [s] of wall time between cuts
  /// --resume RUN: the run in RUN, killed or stopped, continues from its last cut; its config,
  /// input and options come from RUN's checkpoint (every field above but progress, stop and
  /// stop_reason is ignored) and the outputs are those of a run never stopped.
  std::filesystem::path resume;
  /// Discards a checkpoint in out_dir (a run killed or stopped there), which otherwise refuses
  /// the new run.
  bool fresh = false;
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
  /// A stopped run's checkpoint was kept: `gcslam run --resume OUT` continues it.
  bool resumable = false;
  /// --resume: the input messages and scans the cut it resumed from had behind it (-1: a run
  /// from the start).
  int64_t resumed_at_messages = -1, resumed_at_scans = -1;
  int64_t cuts = 0;          ///< cuts written
  double cut_ms_mean = 0;    ///< [ms] per cut (taking every state and writing it)
  bool complete() const { return damage.empty() && stopped.empty(); }
};

/// Throws config::ConfigError or std::runtime_error with a message for the user. Writes every
/// output atomically; outputs of a run that throws are not written. timing.csv and
/// resources.json measure this machine and differ between runs; every other output is
/// identical for the same input and config. A run asked to stop (RunOptions::stop) writes its
/// outputs from what it read, status.json's `complete` false and `stopped` saying why. A run
/// resumed from its cut (RunOptions::resume) writes the same outputs as one never stopped, and
/// says in status.json's `resumes` where it resumed. Throws checkpoint::Refused naming the file
/// and the byte when a checkpoint cannot be resumed (or is in the way of a new run).
RunSummary runOffline(const RunOptions& o);

}  // namespace gcslam::runtime
