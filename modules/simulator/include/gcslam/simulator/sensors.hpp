#pragma once
// Sensor models with the error sources that cause SLAM drift. Defaults come from datasheets
// (cited per field); see modules/simulator/README.md.
#include <Eigen/Geometry>
#include <random>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"
#include "gcslam/simulator/trajectory.hpp"
#include "gcslam/simulator/world.hpp"

namespace gcslam::sim {

struct LidarParams {
  std::string model = "vlp16";  ///< vlp16, rs16, hdl64
  double rate_hz = 10;
  double range_sigma_m = 0.03;  ///< VLP-16: +-3 cm typical accuracy (Velodyne VLP-16 datasheet)
  double min_range_m = 0.5;
  double max_range_m = 100;     ///< VLP-16: 100 m
  double dropout_prob = 0.02;   ///< random no-returns besides weak returns
  double elevation_error_deg = 0.05;  ///< per-ring elevation calibration error, 1-sigma
  /// [deg] elevation error common to every ring (true minus nominal; the points the sensor reports
  /// sit this much too low), on top of the per-ring one: KITTI's HDL-64E needs 0.205 deg.
  double elevation_offset_deg = 0;
  double extrinsic_rot_error_deg = 0.1;   ///< true vs nominal LiDAR-IMU rotation
  double extrinsic_trans_error_m = 0.01;  ///< true vs nominal LiDAR-IMU translation
  std::vector<double> T_body_lidar = {0, 0, 0.3, 0, 0, 0};  ///< nominal: x y z [m], roll pitch yaw [deg]

  /// A VLP-16 without any error, at the body origin (tests and analytic checks).
  static LidarParams noiseFree();
};

/// Beam layout of a sensor: elevations of ring 0 (lowest) upwards, columns per revolution.
struct BeamLayout {
  std::vector<double> elevation_deg;
  int columns = 1800;
};
BeamLayout beamLayout(const std::string& model);  ///< throws std::invalid_argument

struct ImuParams {
  double rate_hz = 200;
  // MEMS-grade defaults, Xsens MTi-630 datasheet: gyro noise density 0.007 deg/s/sqrt(Hz),
  // in-run bias stability 8 deg/h; accelerometer 60 ug/sqrt(Hz), 10 ug (2022).
  double gyro_noise = 0.007 * M_PI / 180;  ///< [rad/s/sqrt(Hz)]
  double accel_noise = 60e-6 * 9.81;       ///< [m/s^2/sqrt(Hz)]
  double gyro_bias_rw = 8.0 * M_PI / 180 / 3600 / 60;  ///< [rad/s^2/sqrt(Hz)]: ~8 deg/h over a minute
  double accel_bias_rw = 10e-6 * 9.81 / 60;           ///< [m/s^3/sqrt(Hz)]
  double gyro_turn_on_bias = 0.2 * M_PI / 180;  ///< [rad/s] 1-sigma per axis
  double accel_turn_on_bias = 0.02;             ///< [m/s^2] 1-sigma per axis
  double gyro_scale_error = 0.001;              ///< 1-sigma per axis (0.1 %)
  double accel_scale_error = 0.001;
  double gravity = 9.80665;                     ///< [m/s^2] local gravity magnitude
  double time_offset_s = 0.0;                   ///< IMU stamps minus true time
};

struct WheelParams {
  bool enabled = false;
  double rate_hz = 50;
  double scale_error = 0.01;      ///< speed scale (tyre radius) error
  double slip_per_grade = 0.2;    ///< speed lost per unit of uphill grade (0.1 grade: 2 %)
  double speed_noise = 0.02;      ///< [m/s] 1-sigma
  double yaw_rate_noise = 0.005;  ///< [rad/s] 1-sigma
};

struct GpsParams {
  bool enabled = true;
  double rate_hz = 5;
  // u-blox ZED-F9P datasheet: RTK 0.01 m + 1 ppm CEP, single 1.5 m CEP; float typical 0.3 m.
  double fixed_sigma_m = 0.015, float_sigma_m = 0.3, single_sigma_m = 1.5;  ///< horizontal
  double vertical_factor = 2.0;   ///< vertical sigma / horizontal sigma
  bool outages_under_trees = true;
  double multipath_prob = 0.01;   ///< per fix, outside RTK fixed
  double multipath_sigma_m = 5.0;
  bool dual_antenna = false;
  double heading_sigma_deg = 0.2;  ///< dual antenna, 1-2 m baseline
  std::vector<double> lever_arm = {0, 0, 0.5};  ///< [m] antenna in the body frame
  double origin_lat_deg = 48.0, origin_lon_deg = 11.0, origin_alt_m = 500;  ///< ENU origin
};

/// One sensor suite on one trajectory, deterministic for a seed.
class LidarSim {
 public:
  LidarSim(const LidarParams& p, uint32_t seed);
  /// One sweep starting at t0 [s], points in the LiDAR frame, T_body_lidar = the nominal one.
  LidarScan scan(const World& world, const SplineTrajectory& traj, double t0, int64_t utime0);
  const Eigen::Isometry3d& nominalExtrinsic() const { return T_nominal_; }
  const Eigen::Isometry3d& trueExtrinsic() const { return T_true_; }
  /// [deg] per ring (0 = lowest): true minus nominal elevation.
  std::vector<double> elevationErrorsDeg() const;
  int64_t raysCast() const { return rays_; }

 private:
  LidarParams p_;
  BeamLayout layout_;
  std::vector<double> elev_true_, elev_nominal_;  ///< [rad] per ring
  Eigen::Isometry3d T_nominal_, T_true_;
  std::mt19937 rng_;
  int64_t rays_ = 0;
  std::vector<Eigen::Vector3f> origins_, dirs_;
  std::vector<Hit> hits_;
};

class ImuSim {
 public:
  ImuSim(const ImuParams& p, uint32_t seed);
  /// The sample at true time t (stamped t + time offset). Advances the bias random walk.
  ImuSample sample(const SplineTrajectory& traj, double t, int64_t utime_origin);
  /// The noise-free, bias-free sample (for tests and as the truth).
  static ImuSample ideal(const SplineTrajectory& traj, double t, double gravity);
  /// [m/s^2] the accelerometer's turn-on bias (before its random walk), body frame.
  const Eigen::Vector3d& accelTurnOnBias() const { return ba0_; }
  /// [rad/s] the gyro's turn-on bias.
  const Eigen::Vector3d& gyroTurnOnBias() const { return bg0_; }

 private:
  ImuParams p_;
  std::mt19937 rng_;
  Eigen::Vector3d bg_, ba_, sg_, sa_, bg0_, ba0_;
};

class WheelSim {
 public:
  WheelSim(const WheelParams& p, uint32_t seed);
  WheelOdom sample(const SplineTrajectory& traj, double t, int64_t utime_origin);

 private:
  WheelParams p_;
  std::mt19937 rng_;
  double scale_;
};

class GpsSim {
 public:
  GpsSim(const GpsParams& p, uint32_t seed);
  GpsFix sample(const World& world, const SplineTrajectory& traj, double t, int64_t utime_origin);

 private:
  GpsParams p_;
  std::mt19937 rng_;
};

}  // namespace gcslam::sim
