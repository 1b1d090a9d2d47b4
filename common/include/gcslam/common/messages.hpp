#pragma once
// The plain types of what the stack's modules publish, one per message type (the sensor inputs
// are in types.hpp). No LCM here: gcslam/lcm/convert.hpp converts each to and from its message,
// with the content checks, in one place; module cores take and return these.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace gcslam {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// How far the odometry trusts its estimate (odometry_t's HEALTH_*).
enum class OdometryHealth : int8_t { Ok = 0, Degraded = 1, Lost = 2, Initialising = 3 };

/// The odometry's estimate for one scan (GCSLAM_ODOMETRY).
struct OdometryEstimate {
  int64_t utime = 0;  ///< [us] the scan's sweep start, the time of the pose
  Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
  Eigen::Vector3d v_body = Eigen::Vector3d::Zero();  ///< [m/s] body frame
  Eigen::Vector3d w_body = Eigen::Vector3d::Zero();  ///< [rad/s] body frame
  Matrix6d covariance = Matrix6d::Identity();  ///< of the pose, body frame (x y z [m], rx ry rz [rad])
  OdometryHealth health = OdometryHealth::Ok;
};

/// A keyframe the odometry selected (GCSLAM_KEYFRAME): its pose, the covariance of its motion
/// since the previous keyframe, and its de-skewed, downsampled cloud.
struct Keyframe {
  int64_t id = 0;     ///< strictly increasing from 0
  int64_t utime = 0;  ///< [us] time of the pose and the cloud
  Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
  /// Of T_prev_this (x y z [m], rx ry rz [rad]); not checked: the graph floors what it cannot use.
  Matrix6d rel_covariance = Matrix6d::Identity();
  std::vector<Eigen::Vector3f> cloud;  ///< [m] body frame
  std::vector<float> intensity;        ///< per point of `cloud` (sensor units); empty: unknown (0)
};

/// The gravity direction measured for one keyframe (GCSLAM_GRAVITY), with the figures that say
/// how trustworthy its IMU window was.
struct GravityMeasurement {
  int64_t keyframe_id = 0;
  int64_t utime = 0;  ///< [us] keyframe time, the window's end
  Eigen::Vector3d up_body = Eigen::Vector3d::UnitZ();  ///< unit "up" in the keyframe's body frame
  double sigma_rad = 0;               ///< [rad] 1-sigma tilt uncertainty of up_body
  int num_samples = 0;                ///< IMU samples in the window
  double window_s = 0;                ///< [s] length of the window
  double gravity_norm_error = 0;      ///< [m/s^2] | |g_k| - g |
  double specific_force_spread = 0;   ///< [m/s^2] RMS spread of the specific force samples
  double mean_angular_rate = 0;       ///< [rad/s] mean |w| over the window
  double velocity_change_rate = 0;    ///< [m/s^2] |v(t1) - v(t0)| / window
  bool is_static = false;             ///< the window was judged static
};

/// A verified loop closure (GCSLAM_LOOP): the pose of keyframe `to_id` in keyframe `from_id`.
struct LoopClosure {
  int64_t utime = 0;    ///< [us] time of keyframe to_id
  int64_t from_id = 0;  ///< the older keyframe
  int64_t to_id = 0;    ///< the newer keyframe
  Eigen::Isometry3d T_from_to = Eigen::Isometry3d::Identity();
  Matrix6d covariance = Matrix6d::Identity();  ///< of T_from_to (x y z [m], rx ry rz [rad])
  double descriptor_distance = 1;  ///< Scan Context distance in [0, 2]
  double fitness_m2 = 0;           ///< [m^2] mean squared inlier distance of the verification
};

/// A keyframe of this session verified against a keyframe of a saved map (GCSLAM_MAP_MATCH,
/// `gcslam run --map`): the saved keyframe's pose in the prior's map frame and this keyframe's
/// pose in the saved one's, so that T_map_body = T_map_prior T_prior_body.
struct MapMatch {
  int64_t utime = 0;            ///< [us] time of keyframe keyframe_id
  int64_t keyframe_id = 0;      ///< this session's
  int64_t map_keyframe_id = 0;  ///< the saved map's
  Eigen::Isometry3d T_map_prior = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_prior_body = Eigen::Isometry3d::Identity();
  Matrix6d covariance = Matrix6d::Identity();  ///< of T_prior_body (x y z [m], rx ry rz [rad])
  double fitness_m2 = 0;        ///< [m^2] of the verification
  /// One of the matches that confirmed the session's place in the map: T_map_session takes the
  /// session's own frame (where its poses were until then) into the map's.
  bool relocalising = false;
  Eigen::Isometry3d T_map_session = Eigen::Isometry3d::Identity();
};

/// One keyframe's optimised pose.
struct KeyframePose {
  int64_t id = 0;
  int64_t utime = 0;  ///< [us]
  Eigen::Isometry3d T_map_body = Eigen::Isometry3d::Identity();
};

/// The optimised keyframe trajectory (GCSLAM_PATH), in id order.
struct KeyframePath {
  int64_t utime = 0;  ///< [us] time of the newest keyframe
  std::string frame_id = "map";
  std::vector<KeyframePose> poses;
};

/// The odometry pose corrected into the map (GCSLAM_POSE), with the odometry's covariance.
struct CorrectedPose {
  int64_t utime = 0;  ///< [us]
  Eigen::Isometry3d T_map_body = Eigen::Isometry3d::Identity();
  Matrix6d covariance = Matrix6d::Identity();  ///< body frame (x y z [m], rx ry rz [rad])
};

/// The occupancy map (GCSLAM_OCTOMAP): an OctoMap OcTree in its binary stream format.
struct OctomapBinary {
  int64_t utime = 0;  ///< [us] time of the newest keyframe in it
  std::string frame_id = "map";
  double resolution_m = 0;  ///< [m] leaf size
  Eigen::Vector3d min_xyz = Eigen::Vector3d::Zero(), max_xyz = Eigen::Vector3d::Zero();  ///< [m] known space
  std::string data;  ///< octomap::OcTree::writeBinary() bytes
};

/// Health of a module's report (status2_t's HEALTH_*).
enum class ModuleHealth : int8_t { Ok = 0, Warn = 1, Error = 2 };

/// One module's report (GCSLAM_STATUS): counters, handler latency, health and its own figures.
struct ModuleStatus {
  int64_t utime = 0;  ///< [us] wall clock of the report (0 where it has none, a finished run)
  std::string module;
  int64_t messages_in = 0, messages_out = 0, drops = 0, errors = 0;
  double latency_mean_ms = 0, latency_p50_ms = 0, latency_p99_ms = 0, latency_max_ms = 0;  ///< [ms]
  ModuleHealth health = ModuleHealth::Ok;
  std::string message;  ///< last warning or error, empty if none
  /// The module's figures, the unit as the name's suffix (tilt_offset_x_rad); NaN: not known yet.
  std::vector<std::pair<std::string, double>> values;
};

}  // namespace gcslam
