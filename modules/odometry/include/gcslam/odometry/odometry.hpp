#pragma once
// The LIO front-end core (no LCM): IMU pre-integration for prediction and de-skewing (or a
// constant-velocity model when the IMU is absent or slower than `imu_min_rate_hz`, as KITTI's
// 10 Hz OXTS), LOAM features, scan-to-map matching against recent keyframes, keyframes.
#include <deque>
#include <functional>
#include <optional>
#include <stdexcept>
#include <vector>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/common/messages.hpp"
#include "gcslam/common/types.hpp"
#include "gcslam/odometry/elevation.hpp"
#include "gcslam/odometry/features.hpp"
#include "gcslam/odometry/local_map.hpp"
#include "gcslam/odometry/prediction.hpp"
#include "gcslam/odometry/preintegration.hpp"
#include "gcslam/odometry/registration.hpp"

namespace gcslam::odometry {

struct Params {
  double imu_min_rate_hz = 50;     ///< [Hz] below this the IMU is used for attitude only
  double init_duration_s = 1.0;    ///< [s] of IMU averaged for the initial attitude
  ImuNoise imu_noise;
  bool deskew = true;
  int threads = 2;                 ///< for features and the correspondence search (1 or 2)
  FeatureParams features;
  double scan_plane_voxel_m = 0.5;  ///< [m] planar features of a scan
  double scan_edge_voxel_m = 0.2;   ///< [m]
  int map_keyframes = 20;           ///< keyframes in the local map
  double map_edge_voxel_m = 0.2, map_plane_voxel_m = 0.4;  ///< [m]
  RegistrationParams registration;
  /// Below this many correspondences (lines + planes) a match is lost: the prediction is kept.
  int lost_below_correspondences = 50;
  double keyframe_distance_m = 1.0, keyframe_angle_deg = 10.0, keyframe_time_s = 2.0;
  double keyframe_cloud_voxel_m = 0.3;  ///< [m] of the cloud published with a keyframe
  double velocity_gain = 0.5;      ///< share of the matching correction taken into the velocity
  bool use_wheel = true;           ///< fuse wheel odometry into the prediction (with a fast IMU)
  double wheel_max_age_s = 0.1;    ///< [s] the wheel sample nearest a scan is used within this
  bool estimate_gyro_bias = true;  ///< update the gyro bias from the matched rotations (fast IMU)
  double gyro_bias_sigma = 3.5e-3; ///< [rad/s] prior when the start is not static (0.2 deg/s)
  double gyro_bias_walk = 1e-5;    ///< [rad/s/sqrt(s)] random walk of the gyro bias
  /// The bootstrap's motion between the first two scans beyond these is a failed match (start
  /// from rest): faster than any ground vehicle, 250 km/h and 5 rad/s.
  double bootstrap_max_speed_mps = 70.0;     ///< [m/s]
  double bootstrap_max_rate_radps = 5.0;     ///< [rad/s]
  /// [s] the longest gap after a restart (restore) the first scan may bridge: predicted by the
  /// motion model, then matched against the restored local map. Longer: GapTooLong (docs/BENCHMARKS.md "Resume").
  double max_gap_s = 5.0;
  /// [s] overload in a live process (the node's, not the core's): when the oldest waiting scan
  /// has waited longer than this, the odometry goes on with the newest and the ones before it
  /// are skipped and counted (late_skipped), so that fed faster than it can go it keeps to the
  /// input's rate on recent scans (lcm::Node::setLateLimit). 0: every scan, however late. Not
  /// used by gcslam run, which handles every scan.
  double skip_late_scans_s = 0.3;
  /// Self-calibration of the LiDAR's common elevation offset (off by default; elevation.hpp).
  ElevationParams elevation;

  static Params fromYaml(const config::Section& s);
};

/// One scan's estimate (what GCSLAM_ODOMETRY carries), with how it was obtained and, when the
/// scan became a keyframe, the keyframe (cloud: de-skewed, downsampled, body frame).
struct Result : OdometryEstimate {
  bool degenerate = false, imu_prediction = false, wheel_prediction = false;
  int edges = 0, planes = 0;
  double rms_residual_m = 0;
  /// [rad] rotation between the predicted and the matched attitude (how good the prediction was)
  double prediction_error_rad = 0;
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();  ///< [rad/s] estimate after this scan
  double deskew_ms = 0, features_ms = 0, registration_ms = 0, map_ms = 0, keyframe_ms = 0;  ///< [ms] where the time went
  double search_ms = 0, solve_ms = 0;  ///< [ms] the two parts of registration_ms
  double total_ms = 0;  ///< [ms] the whole scan
  /// [s] the time since the previous scan this one bridged without the IMU (after a restart), 0 if none
  double bridged_gap_s = 0;
  std::optional<Keyframe> keyframe;
  /// The elevation self-calibration: the pair this keyframe made, and whether the estimate was
  /// applied from this scan on (the local map corrected by elevation_change_rad).
  std::optional<ElevationPair> elevation_pair;
  bool elevation_applied = false;
  double elevation_change_rad = 0;
  double elevation_ms = 0;        ///< [ms] in keyframe_ms
  double elevation_raise_ms = 0;  ///< [ms] raising the scan by the applied correction (in total_ms)
};

/// The first scan after a restore came longer than Params::max_gap_s after the state was saved:
/// the odometry cannot continue in the same frame.
struct GapTooLong : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Knots over a sweep on which de-skewing tabulates the body motion.
constexpr int kDeskewKnots = 64;

/// Moves every point to the LiDAR frame at the sweep start, given the body motion over the
/// whole sweep `d_sweep` = T_b(start)_b(end) (interpolated per point on `knots` steps).
void deskew(std::vector<LidarPoint>& pts, const Eigen::Isometry3d& T_body_lidar,
            const Eigen::Isometry3d& d_sweep, double sweep_s, int knots = kDeskewKnots);

class Odometry {
 public:
  explicit Odometry(const Params& p);
  /// Inputs in any order; each returns the scans it let be processed.
  std::vector<Result> addImu(const ImuSample& s);
  std::vector<Result> addWheel(const WheelOdom& w);
  std::vector<Result> addScan(LidarScan scan);
  /// Processes scans still waiting for IMU data (end of input).
  std::vector<Result> flush();
  bool initialised() const { return initialised_; }

  /// The whole state for a checkpoint, every buffer included; the local map's frames by their
  /// keyframe id only (the caller keeps them: localMap().frames().front() after each keyframe).
  void save(ByteWriter& w) const;
  /// Restores what save() wrote; `frame(id)` gives a local map frame back. The odometry goes on in
  /// the same frame with the next keyframe id; a first scan after a gap bridges it (max_gap_s).
  /// Throws std::runtime_error naming the field.
  void restore(ByteReader& r, const std::function<LocalMapFrame(int64_t)>& frame);
  const LocalMap& localMap() const { return map_; }
  const ElevationCalibrator& elevation() const { return elevation_; }
  /// [us] the time of the newest scan processed (0 before the first)
  int64_t lastScanUtime() const { return utime_prev_; }
  int64_t nextKeyframeId() const { return next_keyframe_id_; }
  /// Scans waiting for the IMU to cover their sweep.
  size_t pending() const { return pending_.size(); }

 private:
  /// The pose predicted for a scan's sweep start, and what the update after matching needs.
  struct Prediction {
    Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
    Eigen::Vector3d v_odom = Eigen::Vector3d::Zero();  ///< [m/s]
    double dt_s = 0;  ///< [s] since the previous scan; 0 for the first
    std::optional<Preintegration> preintegration;  ///< with a fast IMU
  };

  /// Which pending scans a drain processes: those the IMU covers, also every one but the newest
  /// (a new scan arrived: the older ones wait no longer), or all of them (end of input).
  enum class Drain { Ready, AllButNewest, All };
  std::vector<Result> drain(Drain which);
  /// One scan, timed whole (Result::total_ms); de-skews the scan's points in place.
  Result process(LidarScan& scan);
  void processStages(LidarScan& scan, Result& res);
  /// `after_restart`: the first scan after restore(), whose gap the IMU may not cover.
  Prediction predict(const LidarScan& scan, bool fast, Result& res, bool after_restart) const;
  /// True if the IMU buffer covers [t0, t1] [us] without a hole (a restart leaves one).
  bool imuCovers(int64_t t0, int64_t t1) const;
  std::optional<WheelVelocity> wheelAt(int64_t utime) const;
  /// Scan-to-map matching from the prediction: the matched T_odom_body (the prediction if lost).
  Eigen::Isometry3d match(const Features& f, const Eigen::Isometry3d& T_pred, Result& res) const;
  /// Velocity (or twist) and pose after matching T_odom_body = T.
  void updateState(const Eigen::Isometry3d& T, const Prediction& pred, int64_t utime, Result& res);
  bool isKeyframe(const Eigen::Isometry3d& T_odom_body, int64_t utime) const;
  void addKeyframe(const LidarScan& scan, const Features& f, Result& res);
  bool imuFast() const;
  void initialise();
  /// Calls fn(i, dt) for every interval between buffered IMU samples i and i + 1 that overlaps
  /// [t0, t1] [s], with dt [s] the length of the overlap.
  template <class Fn>
  void forEachImuInterval(double t0, double t1, Fn&& fn) const;
  /// Rotation from the body at t0 to the body at t1 [s] from the buffered gyro samples.
  Eigen::Matrix3d integrateGyro(double t0, double t1) const;
  /// De-skews the points of `scan` in place (when enabled) with the body twist (v, w) over its
  /// sweep; with a fast IMU the rotation comes from the gyro instead of w.
  /// Where de-skewing takes the sweep's rotation from: the twist's, or the gyro's (fast IMU).
  enum class SweepRotation { FromTwist, FromGyro };
  void deskewScan(std::vector<LidarPoint>& pts, const LidarScan& scan, const Eigen::Matrix<double, 6, 1>& twist,
                  SweepRotation rotation) const;
  /// Features of de-skewed points, in the body frame, downsampled.
  Features bodyFeatures(const std::vector<LidarPoint>& pts, const LidarScan& scan) const;
  void updateGyroBias(const Preintegration& pre, const Eigen::Matrix3d& dR_matched,
                      const Eigen::Matrix3d& match_cov);
  /// Initial twist and velocity from registering the second scan against the first.
  void bootstrap(const LidarScan& first, const LidarScan& second);

  Params p_;
  std::deque<ImuSample> imu_;
  std::deque<WheelOdom> wheel_;
  std::deque<LidarScan> pending_;
  bool initialised_ = false, have_prev_ = false, bootstrapped_ = false;
  double gravity_mps2_ = 9.80665;  ///< [m/s^2] magnitude measured at initialisation
  Eigen::Vector3d gyro_bias_ = Eigen::Vector3d::Zero();   ///< [rad/s] body frame
  Eigen::Vector3d accel_bias_ = Eigen::Vector3d::Zero();  ///< [m/s^2] body frame (left to the graph)
  Eigen::Matrix3d P_gyro_bias_ = Eigen::Matrix3d::Identity() * 1e-5;  ///< [rad^2/s^2] covariance of gyro_bias_
  int bias_rejections_ = 0;  ///< gated bias innovations in a row
  Eigen::Isometry3d T_odom_body_ = Eigen::Isometry3d::Identity();  ///< at the last scan's sweep start
  /// Body-frame (v [m/s], w [rad/s]) of the constant-velocity mode (no fast IMU).
  Eigen::Matrix<double, 6, 1> twist_body_ = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Vector3d v_odom_ = Eigen::Vector3d::Zero();  ///< [m/s] velocity in the odom frame
  Eigen::Vector3d w_body_ = Eigen::Vector3d::Zero();  ///< [rad/s] the last scan's body rate
  bool restored_ = false;  ///< restored and no scan processed since (the gap check)
  int64_t utime_prev_ = 0;  ///< [us] the last scan's sweep start
  LocalMap map_;
  ElevationCalibrator elevation_;
  Eigen::Isometry3d T_odom_last_keyframe_ = Eigen::Isometry3d::Identity();
  int64_t utime_last_keyframe_ = 0, next_keyframe_id_ = 0;
};

}  // namespace gcslam::odometry
