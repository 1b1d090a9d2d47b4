#pragma once
// What every process of the stack reads from its config: the channel names, the runtime
// settings and the list of modules, loaded once by loadStackConfig() (file, --set overrides,
// validation) for `gcslam run`, `gcslam launch`, `gcslam-player` and every module's main.
// Each module reads its own section from `StackConfig::config`.
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/lcm/node.hpp"

namespace gcslam::lcm {

/// Channel names (config section `channels`). Names are UPPER_SNAKE and never contain '.'.
struct Channels {
  std::string lidar = "GCSLAM_LIDAR";
  std::string imu = "GCSLAM_IMU";
  std::string wheel = "GCSLAM_WHEEL";
  std::string gps = "GCSLAM_GPS";
  std::string odometry = "GCSLAM_ODOMETRY";
  std::string keyframe = "GCSLAM_KEYFRAME";
  std::string gravity = "GCSLAM_GRAVITY";
  std::string loop = "GCSLAM_LOOP";
  std::string map_match = "GCSLAM_MAP_MATCH";
  std::string path = "GCSLAM_PATH";
  std::string pose = "GCSLAM_POSE";
  std::string octomap = "GCSLAM_OCTOMAP";
  std::string status = "GCSLAM_STATUS";

  static Channels fromYaml(const config::Section& s);
  std::vector<std::string> inputs() const { return {lidar, imu, wheel, gps}; }
};

/// Config section `runtime`.
struct RuntimeParams {
  /// LCM URL of the multi-process mode. ttl=0 keeps multicast on the host; the receive buffer
  /// must hold a whole cloud (the default socket buffer drops 30k-point clouds).
  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";
  std::string log_level = "info";  ///< debug, info, warn, error
  double status_period_s = 1.0;    ///< [s] wall-clock period of GCSLAM_STATUS
  double max_input_gap_s = 1.0;    ///< [s] a larger step between samples of one sensor is a gap
  /// [MB] largest record an input file may hold (an LCM log event, a rawlog object, a bag
  /// message): a length field above it is damage, never an allocation.
  double max_record_mb = 512;
  /// A finished run folder to come back to (`--map`): the session localises in its map.
  std::string map;
  /// What the session does with it: `localise` (the map is fixed; the session is placed in its
  /// frame; the map's OctoMap served). `extend`: placed the same way, the session's own map built,
  /// and at the end the map and the session merged into OUT/extended (gcslam merge).
  std::string map_mode = "localise";
  /// [s] gcslam run reads its input from this long after the input's first message, for
  /// input_duration_s (0: to the end): one recording split into sessions.
  double input_start_s = 0, input_duration_s = 0;
  /// gcslam run: a module no other one hears (the mapping) on a thread of its own, beside the
  /// others; the outputs are the same either way (not with --record, whose log order would not be).
  bool module_threads = true;
  /// gcslam launch: the niceness of the modules whose work may fall behind (the mapping, loop
  /// verification), so that an overloaded machine gives its cores to the odometry and the graph
  /// first (0: the same as the others).
  int backend_nice = 5;
  /// A ROS 1 or ROS 2 bag as gcslam run's input: its topics (chosen as `gcslam import rosbag`
  /// chooses them: with the LiDAR or the IMU empty, each empty one is the bag's only one of its
  /// type) and the LiDAR's extrinsic "x y z qw qx qy qz" (empty: identity).
  std::string bag_lidar, bag_imu, bag_gps, bag_odom, bag_T_body_lidar;

  static RuntimeParams fromYaml(const config::Section& s);
  log::Level logLevel() const { return log::parseLevel(log_level); }
  uint64_t maxRecordBytes() const { return static_cast<uint64_t>(max_record_mb * 1024 * 1024); }
};

/// The config of one process of the stack, validated.
struct StackConfig {
  config::Config config;             ///< the whole file with the overrides applied
  Channels channels;
  RuntimeParams runtime;
  std::vector<std::string> modules;  ///< the `modules:` list (each one part of this build)

  /// Options of a node in the multi-process mode (periodic status on the status channel).
  NodeOptions nodeOptions() const { return NodeOptions{channels.status, runtime.status_period_s}; }
};

/// Reads `file` (an empty path: the built-in defaults), applies the `key=value` overrides in
/// order, and validates what every process shares: top-level sections, channels, runtime, the
/// module list. Throws config::ConfigError naming the file and the key.
StackConfig loadStackConfig(const std::filesystem::path& file,
                            const std::vector<std::string>& overrides = {});

/// Modules of this build, in pipeline order (from CMake's gcslam_add_module_node calls).
const std::vector<std::string>& stackModules();
/// Top-level config sections every process accepts: modules, channels, runtime, simulator
/// and one per module of this build.
std::set<std::string> stackSections();

/// The checkpoint options of `module` keeping its checkpoint in RUN/checkpoint of `run_dir`, for
/// `session`, tied to the module's config section.
CheckpointOptions checkpointOptions(const StackConfig& sc, const std::string& module, const std::filesystem::path& run_dir,
                                    const std::string& session, CheckpointOptions::Trigger trigger);
/// RUN/checkpoint.
std::filesystem::path checkpointDir(const std::filesystem::path& run_dir);

/// Splits "a,b,c" (for --modules), dropping empty items.
std::vector<std::string> splitList(const std::string& text);

}  // namespace gcslam::lcm
