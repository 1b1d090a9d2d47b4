#pragma once
// Plain sensor structs shared by the io library and the module cores. No LCM here: nodes
// convert with gcslam/lcm/convert.hpp.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace gcslam {

struct LidarPoint {
  float x = 0, y = 0, z = 0;  ///< [m] LiDAR frame
  float intensity = 0;        ///< sensor units
  int16_t ring = -1;          ///< beam index, 0 = lowest; -1 unknown
  float t = 0;                ///< [s] time since the sweep start
};

struct LidarScan {
  int64_t utime = 0;                 ///< [us] sweep start
  std::string frame_id = "lidar";
  float sweep_duration = 0.1f;       ///< [s]
  int num_rings = 0;                 ///< 0 if unknown
  Eigen::Isometry3d T_body_lidar = Eigen::Isometry3d::Identity();
  std::vector<LidarPoint> points;
};

struct ImuSample {
  int64_t utime = 0;                          ///< [us]
  std::string frame_id = "body";
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();  ///< [rad/s] body
  Eigen::Vector3d specific_force = Eigen::Vector3d::Zero();    ///< [m/s^2] body, +g up at rest
  std::optional<Eigen::Quaterniond> q_world_body;              ///< attitude, if the IMU gives one
};

struct WheelOdom {
  int64_t utime = 0;  ///< [us]
  std::string frame_id = "body";
  Eigen::Vector3d linear_velocity = Eigen::Vector3d::Zero();   ///< [m/s] body
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();  ///< [rad/s] body
  Eigen::Matrix<double, 6, 1> velocity_variance =
      Eigen::Matrix<double, 6, 1>::Constant(1e-2);  ///< [m^2/s^2, rad^2/s^2]
};

enum class FixType : int8_t { None = 0, Single = 1, Dgps = 2, Float = 3, Fixed = 4 };
const char* toString(FixType t);
/// The 1-sigma horizontal error [m] of a fix type when a receiver gives no covariance (an NMEA
/// GGA: sigma = HDOP x this), see ALGORITHMS.md "GPS factor".
double fixTypeSigmaM(FixType t);

struct GpsFix {
  int64_t utime = 0;  ///< [us]
  std::string frame_id = "gps";
  FixType fix_type = FixType::None;
  int num_satellites = -1;
  double latitude_deg = 0, longitude_deg = 0, altitude_m = 0;  ///< WGS84
  Eigen::Matrix3d cov_enu = Eigen::Matrix3d::Zero();           ///< [m^2]
  std::optional<double> heading_enu_rad;  ///< [rad] body x yaw, CCW from east (dual antenna)
  double heading_sigma_rad = 0;           ///< [rad]
};

/// One input measurement, as read from a rawlog, a dataset or a driver.
using SensorEvent = std::variant<LidarScan, ImuSample, WheelOdom, GpsFix>;

int64_t eventUtime(const SensorEvent& e);
const char* eventKind(const SensorEvent& e);  ///< "lidar", "imu", "wheel", "gps"

/// A timestamped pose T_world_body.
struct StampedPose {
  int64_t utime = 0;  ///< [us]
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
};

}  // namespace gcslam
