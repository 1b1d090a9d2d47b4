#pragma once
// `gcslam launch`: every module as its own process on udpm://, with drivers, a replay or a player
// as sources and optional recording; logs per process under <logs>/<run>/; crashed processes
// restarted with backoff and counted on GCSLAM_STATUS (each resumes from its checkpoint in the
// run folder, docs/DECISIONS.md 78); an ordered stop on Ctrl-C or SIGTERM. The run folder gets
// gcslam run's trajectory.tum, pose.tum, odometry.tum and status.json, rewritten as it goes.
#include <filesystem>
#include <string>
#include <vector>

namespace gcslam::runtime {

struct LaunchOptions {
  std::filesystem::path config;
  std::vector<std::string> overrides;
  std::vector<std::string> modules;
  bool modules_given = false;
  std::vector<std::string> drivers;  ///< gcslam-driver-<name> sources (default: drivers.start)
  bool drivers_given = false;
  /// Restarts of a process in a row (each crash within 30 s of its start); one more fails the
  /// launch. A process that ran longer before it crashed starts the count afresh.
  int max_restarts = 5;
  std::string replay;         ///< LCM log replayed with lcm-logplayer
  std::string input;          ///< rawlog or KITTI drive published with gcslam-player
  double speed = 1.0;         ///< replay / player speed factor (player: 0 = as fast as possible)
  bool record = false;        ///< record every channel with lcm-logger into <run>/run.lcmlog
  std::string lcm_url;        ///< empty: runtime.lcm_url of the config
  std::filesystem::path logs_dir = "logs";
  std::string run_name;       ///< empty: the local time, YYYYmmdd-HHMMSS
  double linger_s = 2.0;      ///< [s] kept running after the source ends, to drain
  /// [s] a module's time to save its outputs after SIGINT before it is killed (the final maps
  /// of a long run take tens of seconds); sources and the logger get 5 s.
  double stop_timeout_s = 300;
  std::filesystem::path bin_dir;  ///< where gcslam-<module> and gcslam-player are
  /// Continue the run folder <logs>/<run> from its modules' checkpoints (its session; its
  /// launch.json's --input or --replay when none is given; the player starts where the
  /// checkpoints leave off). Without it, a folder holding checkpoints is refused unless `fresh`.
  bool resume = false;
  bool fresh = false;  ///< discard the run folder's checkpoints and start a new session
  /// [s] how often trajectory.tum, pose.tum, odometry.tum and status.json are rewritten
  double outputs_period_s = 1.0;
};

/// Returns the process exit code: 0 if every process stopped cleanly.
int launch(const LaunchOptions& o);

}  // namespace gcslam::runtime
