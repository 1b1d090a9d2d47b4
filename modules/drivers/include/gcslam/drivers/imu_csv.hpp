#pragma once
// The IMU line protocol any IMU can be bridged to (modules/drivers/README.md, "IMU lines"):
//   utime_us,gx,gy,gz,ax,ay,az[,qw,qx,qy,qz]
// angular rate [rad/s] and specific force [m/s^2] in the IMU frame (+g up at rest), an optional
// attitude quaternion; `utime_us` the sample's time in microseconds since the Unix epoch, or 0
// to have the driver stamp it with the arrival time. Lines starting with '#' are comments.
// No LCM.
#include <optional>
#include <string>

#include "gcslam/common/types.hpp"

namespace gcslam::drivers {

struct ImuLine {
  std::optional<ImuSample> sample;  ///< set for a sample line
  bool comment = false;             ///< blank or '#'
  std::string error;                ///< set for a line that is neither
};

/// Parses one line; `arrival_utime` stamps a sample whose time field is 0.
ImuLine parseImuLine(const std::string& raw, int64_t arrival_utime, const std::string& frame_id = "body");

/// The line of a sample (full precision), the inverse of parseImuLine.
std::string imuLine(const ImuSample& s);

}  // namespace gcslam::drivers
