#pragma once
// Parameters shared by every process of the stack: channel names and runtime settings.
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"

namespace gcslam::runtime {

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

  static RuntimeParams fromYaml(const config::Section& s);
};

/// The `modules:` list of a config (empty if absent); throws ConfigError on a non-list.
std::vector<std::string> modulesOf(const config::Config& cfg);

/// Splits "a,b,c" (for --modules).
std::vector<std::string> splitList(const std::string& text);

}  // namespace gcslam::runtime
