#pragma once
// The gravity extractor core (no LCM): for every keyframe, the "up" direction in the body frame
// measured by the IMU over a window ending at the keyframe, with the platform's own
// acceleration removed by the odometry's relative motion, so that it holds while accelerating
// and turning. docs/DECISIONS.md 36 and modules/gravity/README.md give the derivation.
//
// In the keyframe's body frame k (tilt-free: only relative poses of the odometry enter):
//   p_k(t) = p0 + v0 (t - t0) + P(t) - g_k (t - t0)^2 / 2,
//   P(t) = int_t0^t int_t0^s R_kb(tau) f_b(tau) dtau ds,
// with f_b the specific force, R_kb(t) the rotation from the body at t to the body at t_k
// (the gyro, bias removed: the odometry's own attitude can swing by a degree within seconds,
// docs/DECISIONS.md 36) and g_k = g u_k the gravity vector "up" in k. The odometry positions
// p_k(t_j) of the window give a linear least-squares problem in (p0, v0, g_k); its covariance
// gives the sigma of the tilt. A static window (no rotation, no displacement, a steady
// accelerometer) measures u_k as the mean specific force directly, and the gyro bias as the
// mean rate; while moving, the bias is the one that makes the gyro's rotation over
// `bias_horizon_s` agree with the odometry's (a 3-state Kalman filter).
#include <Eigen/Geometry>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/common/messages.hpp"
#include "gcslam/common/types.hpp"

namespace gcslam::gravity {

struct Params {
  /// [s] a window reaches back at least this far: the tilt error from the odometry's position
  /// noise falls as T^-2.5 (demo route, our odometry: worst 0.47 deg at 2 s, 0.15 deg at 3 s)
  double min_window_s = 3.0;
  double max_window_s = 5.0;        ///< [s] and at most this far (normally: the previous keyframe)
  /// Windows longer than the keyframe spacing overlap and their errors are shared: each
  /// measurement's sigma is inflated by sqrt(window / spacing) so that the graph, which takes
  /// them as independent, gets the information of the time they cover once.
  bool decorrelate_overlap = true;
  double gravity_mps2 = 9.80665;    ///< [m/s^2] local gravity magnitude
  double accel_noise = 6e-4;        ///< [m/s^2/sqrt(Hz)] accelerometer white noise density
  double gyro_noise = 1.2e-4;       ///< [rad/s/sqrt(Hz)] gyro white noise density
  double gyro_bias_sigma = 3.5e-3;  ///< [rad/s] prior of the gyro bias (0.2 deg/s)
  double gyro_bias_walk = 1e-5;     ///< [rad/s/sqrt(s)] random walk of the gyro bias
  double bias_horizon_s = 10.0;     ///< [s] gyro against odometry rotation, once per horizon
  double odometry_rotation_sigma_rad = 3e-3;  ///< [rad] odometry's rotation error over a horizon
  double position_sigma_m = 0.005;  ///< [m] floor of the odometry's position noise in the fit
  double sigma_floor_rad = 3e-4;    ///< [rad] no measurement is more certain than this
  double sigma_ceiling_rad = 0.05;  ///< [rad] less certain ones are not published
  double max_norm_error_mps2 = 0.5; ///< [m/s^2] | |g_k| - g | beyond this: window rejected
  // A window is static when all of these hold (then u_k is the mean specific force).
  double static_max_rate_radps = 0.01;        ///< [rad/s] RMS spread of the gyro about its mean
  double static_max_displacement_m = 0.03;    ///< [m] odometry motion over the window
  double static_max_rotation_rad = 0.005;     ///< [rad] odometry rotation over the window
  double static_max_force_spread_mps2 = 0.05; ///< [m/s^2] RMS spread of the specific force

  static Params fromYaml(const config::Section& s);
};

/// One odometry pose (GCSLAM_ODOMETRY): T_odom_body at a scan's time.
struct OdometryPose {
  int64_t utime = 0;  ///< [us]
  Eigen::Isometry3d T_odom_body = Eigen::Isometry3d::Identity();
};

/// The measured up direction of one keyframe: what GCSLAM_GRAVITY carries (its `sigma_rad` the
/// window's share, see decorrelate_overlap), and the window's own sigma.
struct Measurement : GravityMeasurement {
  double window_sigma_rad = 0;  ///< [rad] 1-sigma of the window's own estimate
};

/// A keyframe whose window gave no usable measurement, and why.
struct Rejection {
  int64_t keyframe_id = 0, utime = 0;
  std::string reason;
};

struct Output {
  std::vector<Measurement> measurements;
  std::vector<Rejection> rejections;
};

class Extractor {
 public:
  explicit Extractor(const Params& p);
  /// Inputs in time order per stream; each call returns the keyframes it let be measured.
  Output addImu(const ImuSample& s);
  Output addOdometry(const OdometryPose& pose);
  Output addKeyframe(int64_t id, int64_t utime);
  /// Measures what is still queued with the data there is (end of input).
  Output flush();
  size_t queued() const { return pending_.size(); }

  /// Whether a saved state keeps the IMU buffer: gcslam run's cuts do (a resume then equals the
  /// run it continues); a live process's do not (after a restart the IMU before the outage is of
  /// no use: a window cannot cross the hole the outage leaves).
  enum class ImuBuffer { Keep, Leave };
  /// Its state for a checkpoint.
  void save(ByteWriter& w, ImuBuffer imu) const;
  /// Restores what save() wrote. Throws std::runtime_error naming the field.
  void restore(ByteReader& r);

 private:
  struct Pending {
    int64_t id, utime;
  };
  struct Window;  ///< the samples of one keyframe's window, in its body frame
  /// Which queued keyframes a drain measures: those whose data are in, or all of them (end of
  /// input, with the data there is).
  enum class Drain { Ready, All };
  Output drain(Drain which);
  /// Gyro bias from the odometry's rotation over the last horizon ending at `utime`.
  void updateBiasFromOdometry(int64_t utime);
  void updateBias(const Eigen::Vector3d& residual, const Eigen::Matrix3d& J, double sigma2);
  /// A measurement of the keyframe, or the reason there is none: the window gathered, then its
  /// four stages (gravity.cpp: the force integrated, the window's statistics, the fit, the sigma).
  std::optional<Measurement> measure(const Pending& kf, std::string* why);
  struct ForceIntegral;
  struct WindowStats;
  struct GravityFit {
    Eigen::Vector3d g_k = Eigen::Vector3d::Zero();  ///< [m/s^2] gravity in the keyframe's frame
    double tilt_var = 0;                            ///< [rad^2] of its direction, from the fit
  };
  std::optional<ForceIntegral> integrateForce(const Window& w) const;
  WindowStats windowStatistics(const Window& w, Measurement& m) const;
  GravityFit fitMoving(const Window& w, const ForceIntegral& f, Measurement& m) const;
  bool finishMeasurement(const Pending& kf, const GravityFit& fit, Measurement& m, std::string* why) const;
  bool gatherWindow(const Pending& kf, Window& w, std::string* why) const;
  void trim();

  Params p_;
  std::deque<ImuSample> imu_;
  std::deque<OdometryPose> odometry_;
  std::deque<Pending> pending_;
  int64_t last_keyframe_utime_ = -1;
  Eigen::Vector3d gyro_bias_ = Eigen::Vector3d::Zero();  ///< [rad/s]
  Eigen::Matrix3d P_bias_;                               ///< [rad^2/s^2] its covariance
  int64_t bias_utime_ = -1;  ///< [us] last update of the bias (horizon start of the next)

 public:
  const Eigen::Vector3d& gyroBias() const { return gyro_bias_; }
};

}  // namespace gcslam::gravity
