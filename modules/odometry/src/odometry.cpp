#include "gcslam/odometry/odometry.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

#include "gcslam/common/elevation.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/state_io.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/common/timer.hpp"

namespace gcslam::odometry {

namespace {

// Buffers: a few seconds, enough for initialisation and the longest gap between scans.
constexpr int64_t kImuBufferUs = 5'000'000;    ///< [us]
constexpr int64_t kWheelBufferUs = 5'000'000;  ///< [us]
constexpr size_t kMinImuSamplesForRate = 3;    ///< samples before the IMU rate is judged
// A static start (all four hold over init_duration_s) also gives the gyro bias.
constexpr int kStaticMinSamples = 10;
constexpr double kStaticMaxMeanRateRadps = 0.02;  ///< [rad/s] |mean gyro|
constexpr double kStaticMaxRateStdRadps = 0.01;   ///< [rad/s] gyro spread
constexpr double kStaticMaxForceStdMps2 = 0.2;    ///< [m/s^2] accelerometer spread
constexpr double kMinGyroBiasVariance = 1e-10;    ///< [rad^2/s^2] floor of the static estimate's
// The bootstrap: the first two scans further apart than this are not one motion.
constexpr double kBootstrapMaxGapS = 1.0;  ///< [s]
// Gyro bias filter (updateGyroBias).
constexpr double kMatchRotationFloorVar = 9e-8;  ///< [rad^2] (3e-4 rad)^2 added to the noise
constexpr double kChi2Gate3Dof999 = 16.27;       ///< 99.9 % quantile of chi-square, 3 DoF
constexpr int kBiasResetAfterRejections = 20;    ///< gated innovations in a row
constexpr double kMinWheelVariance = 1e-6;       ///< [m^2/s^2] floor of a wheel speed variance
/// A fast IMU's samples further apart than this leave a hole (a restart's) the motion model bridges.
constexpr int64_t kMaxImuHoleUs = 100'000;       ///< [us]

// exp and log on SO(3) x R^3 (rotation through the SO(3) exponential, translation taken as
// it is): not the SE(3) exponential, whose translation couples with the rotation. First order
// in the translation, which is fine over one sweep.
Eigen::Isometry3d expSO3xR3(const Eigen::Matrix<double, 6, 1>& xi) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = expSO3(xi.tail<3>());
  T.translation() = xi.head<3>();
  return T;
}
Eigen::Matrix<double, 6, 1> logSO3xR3(const Eigen::Isometry3d& T) {
  Eigen::Matrix<double, 6, 1> xi;
  xi.head<3>() = T.translation();
  xi.tail<3>() = logSO3(T.linear());
  return xi;
}

}  // namespace

Params Params::fromYaml(const config::Section& s) {
  using config::Range;
  Params p;
  s.get("imu_min_rate_hz", p.imu_min_rate_hz, {1, 10000})
      .get("init_duration_s", p.init_duration_s, Range::positive(60))
      .get("gyro_noise", p.imu_noise.gyro, Range::positive(1))
      .get("accel_noise", p.imu_noise.accel, Range::positive(10))
      .get("deskew", p.deskew)
      .get("threads", p.threads, {1, 64})
      .get("scan_plane_voxel_m", p.scan_plane_voxel_m, {0.01, 10})
      .get("scan_edge_voxel_m", p.scan_edge_voxel_m, {0.01, 10})
      .get("map_keyframes", p.map_keyframes, {1, 1000})
      .get("map_edge_voxel_m", p.map_edge_voxel_m, {0.01, 10})
      .get("map_plane_voxel_m", p.map_plane_voxel_m, {0.01, 10})
      .get("keyframe_distance_m", p.keyframe_distance_m, {0, 1000})
      .get("keyframe_angle_deg", p.keyframe_angle_deg, {0, 180})
      .get("keyframe_time_s", p.keyframe_time_s, {0, 3600})
      .get("keyframe_cloud_voxel_m", p.keyframe_cloud_voxel_m, {0.01, 10})
      .get("velocity_gain", p.velocity_gain, Range::positive(1))
      .get("use_wheel", p.use_wheel)
      .get("wheel_max_age_s", p.wheel_max_age_s, Range::positive(60))
      .get("gyro_bias_sigma", p.gyro_bias_sigma, Range::positive(1))
      .get("gyro_bias_walk", p.gyro_bias_walk, {0, 1})
      .get("estimate_gyro_bias", p.estimate_gyro_bias)
      .get("lost_below_correspondences", p.lost_below_correspondences, {0, 1000000})
      .get("bootstrap_max_speed_mps", p.bootstrap_max_speed_mps, Range::positive(100))
      .get("bootstrap_max_rate_radps", p.bootstrap_max_rate_radps, Range::positive(50))
      .get("max_gap_s", p.max_gap_s, Range::positive(3600))
      .get("skip_late_scans_s", p.skip_late_scans_s, {0, 60});
  p.elevation = ElevationParams::fromYaml(s.sub("elevation"));
  if (p.elevation.enabled && p.elevation.keep_keyframes < p.map_keyframes)
    throw config::ConfigError(s.path() + ".elevation.keep_keyframes (" + std::to_string(p.elevation.keep_keyframes) +
                              ") must be at least map_keyframes (" + std::to_string(p.map_keyframes) +
                              "): the local map's frames are corrected with the poses it keeps");
  const auto f = s.sub("features");
  f.get("sectors", p.features.sectors, {1, 360})
      .get("edges_per_sector", p.features.edges_per_sector, {0, 10000})
      .get("edge_threshold", p.features.edge_threshold, Range::positive(1e6))
      .get("plane_threshold", p.features.plane_threshold, Range::positive(1e6))
      .get("occlusion_jump_m", p.features.occlusion_jump_m, Range::positive(100))
      .get("parallel_ratio", p.features.parallel_ratio, {0, 1})
      .get("reject_silhouettes", p.features.reject_silhouettes)
      .get("min_range_m", p.features.min_range_m, {0, 1000})
      .get("max_range_m", p.features.max_range_m, Range::positive(1000));
  f.checkNoUnknownKeys();
  if (p.features.min_range_m >= p.features.max_range_m)
    throw config::ConfigError(f.path() + ".min_range_m (" + std::to_string(p.features.min_range_m) +
                              ") must be below max_range_m (" + std::to_string(p.features.max_range_m) + ")");
  const auto r = s.sub("registration");
  r.get("outer_iterations", p.registration.outer_iterations, {1, 100})
      .get("solver_iterations", p.registration.solver_iterations, {1, 1000})
      .get("max_corr_dist_m", p.registration.max_corr_dist_m, Range::positive(100))
      .get("huber_m", p.registration.huber_m, Range::positive(100))
      .get("degeneracy_eigen", p.registration.degeneracy_eigen, {0, 1e9})
      .get("residual_sigma_m", p.registration.residual_sigma_m, Range::positive(10))
      .get("line_ratio", p.registration.line_ratio, Range::positive(1e6))
      .get("plane_ratio", p.registration.plane_ratio, Range::positive(1e6))
      .get("neighbours", p.registration.neighbours, {3, static_cast<double>(kMaxNeighbours)})
      .get("plane_max_offset_m", p.registration.plane_max_offset_m, Range::positive(100))
      .get("min_correspondences", p.registration.min_correspondences, {1, 1000000});
  r.checkNoUnknownKeys();
  s.checkNoUnknownKeys();
  p.registration.threads = p.threads;
  return p;
}

void deskew(std::vector<LidarPoint>& pts, const Eigen::Isometry3d& T_body_lidar, const Eigen::Isometry3d& d_sweep,
            double sweep_s, int knots) {
  // Body motion at fraction s of the sweep: exp(s log(d_sweep)), translation linear in s,
  // tabulated on `knots` + 1 knots; a point at time t moves into the LiDAR frame at the sweep
  // start: p_l0 = T_lb T_b0_bt T_bl p_lt, T_bl = T_body_lidar.
  const Eigen::Isometry3d T_lb = T_body_lidar.inverse();
  const Eigen::Vector3d w = logSO3(d_sweep.linear());
  std::vector<Eigen::Matrix3f> R(knots + 1);
  std::vector<Eigen::Vector3f> t(knots + 1);
  for (int k = 0; k <= knots; ++k) {
    const double s = double(k) / knots;
    Eigen::Isometry3d d = Eigen::Isometry3d::Identity();
    d.linear() = expSO3(s * w);
    d.translation() = s * d_sweep.translation();
    const Eigen::Isometry3d T = T_lb * d * T_body_lidar;
    R[k] = T.linear().cast<float>();
    t[k] = T.translation().cast<float>();
  }
  const float scale = static_cast<float>(knots / sweep_s);
  for (auto& q : pts) {
    // Between the two knots around the point's time, linearly (second-order accurate).
    const float u = std::clamp(q.t * scale, 0.0f, static_cast<float>(knots));
    const int k = std::min(static_cast<int>(u), knots - 1);
    const float f = u - k;
    const Eigen::Vector3f p(q.x, q.y, q.z);
    const Eigen::Vector3f x = (1 - f) * (R[k] * p + t[k]) + f * (R[k + 1] * p + t[k + 1]);
    q.x = x.x();
    q.y = x.y();
    q.z = x.z();
  }
}

Odometry::Odometry(const Params& p)
    : p_(p), map_(p.map_keyframes, p.map_edge_voxel_m, p.map_plane_voxel_m, p.threads), elevation_(p.elevation) {}

bool Odometry::imuFast() const {
  if (imu_.size() < kMinImuSamplesForRate) return false;
  const double span = utimeToSeconds(imu_.back().utime - imu_.front().utime);
  return span > 0 && (imu_.size() - 1) / span >= p_.imu_min_rate_hz;
}

std::vector<Result> Odometry::addImu(const ImuSample& s) {
  if (!imu_.empty() && s.utime <= imu_.back().utime) return {};
  imu_.push_back(s);
  while (imu_.size() > 2 && imu_.back().utime - imu_.front().utime > kImuBufferUs) imu_.pop_front();
  return drain(Drain::Ready);
}

std::vector<Result> Odometry::addWheel(const WheelOdom& w) {
  wheel_.push_back(w);
  while (wheel_.size() > 2 && wheel_.back().utime - wheel_.front().utime > kWheelBufferUs) wheel_.pop_front();
  return {};
}

std::vector<Result> Odometry::addScan(LidarScan scan) {
  pending_.push_back(std::move(scan));
  return drain(Drain::AllButNewest);
}

std::vector<Result> Odometry::flush() { return drain(Drain::All); }

std::vector<Result> Odometry::drain(Drain which) {
  const bool force_all = which == Drain::All;
  std::vector<Result> out;
  while (!pending_.empty()) {
    LidarScan& s = pending_.front();
    const int64_t end = s.utime + secondsToUtime(s.sweep_duration);
    const bool older = which == Drain::AllButNewest && pending_.size() > 1;
    // With a fast IMU, wait for it to cover the sweep (de-skewing and prediction need it).
    const bool ready = !imuFast() || (!imu_.empty() && imu_.back().utime >= end);
    if (!(ready || older || force_all)) break;
    if (!initialised_) initialise();
    // The motion at the start is unknown (a moving start, or KITTI without a fast IMU): wait
    // for the second scan and estimate it from the first two before de-skewing either.
    if (!bootstrapped_) {
      if (pending_.size() < 2 && !force_all) break;
      if (pending_.size() >= 2) bootstrap(pending_[0], pending_[1]);
      bootstrapped_ = true;
    }
    out.push_back(process(s));
    pending_.pop_front();
  }
  return out;
}

void Odometry::initialise() {
  // Gravity-aligned attitude from the mean specific force of the first IMU samples (static or
  // moving: over a second, the platform's own acceleration averages out); never assume level
  // unless there is no IMU at all.
  initialised_ = true;
  if (imu_.empty()) return;
  Eigen::Vector3d f = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
  int n = 0;
  const int64_t t0 = imu_.front().utime;
  for (const auto& s : imu_) {
    if (s.utime - t0 > secondsToUtime(p_.init_duration_s)) break;
    f += s.specific_force;
    w += s.angular_velocity;
    ++n;
  }
  f /= n;
  w /= n;
  double wvar = 0, fvar = 0;
  for (int i = 0; i < n; ++i) {
    wvar += (imu_[i].angular_velocity - w).squaredNorm();
    fvar += (imu_[i].specific_force - f).squaredNorm();
  }
  wvar /= n;
  fvar /= n;
  gravity_mps2_ = f.norm();
  const double roll = std::atan2(f.y(), f.z());
  const double pitch = std::atan2(-f.x(), std::hypot(f.y(), f.z()));
  const bool is_static = n >= kStaticMinSamples && w.norm() < kStaticMaxMeanRateRadps &&
                         std::sqrt(wvar) < kStaticMaxRateStdRadps && std::sqrt(fvar) < kStaticMaxForceStdMps2;
  // The bias's uncertainty: the sample variance over n samples, or the turn-on prior otherwise.
  P_gyro_bias_ = Eigen::Matrix3d::Identity() * p_.gyro_bias_sigma * p_.gyro_bias_sigma;
  if (is_static) {
    gyro_bias_ = w;
    P_gyro_bias_ = Eigen::Matrix3d::Identity() * std::max(wvar / 3 / n, kMinGyroBiasVariance);
  }
  T_odom_body_.linear() = rotationYpr(0, pitch, roll);
}

template <class Fn>
void Odometry::forEachImuInterval(double t0, double t1, Fn&& fn) const {
  for (size_t i = 0; i + 1 < imu_.size(); ++i) {
    const double a = utimeToSeconds(imu_[i].utime), b = utimeToSeconds(imu_[i + 1].utime);
    const double lo = std::max(a, t0), hi = std::min(b, t1);
    if (hi <= lo) continue;
    fn(i, hi - lo);
  }
}

Eigen::Matrix3d Odometry::integrateGyro(double t0, double t1) const {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  forEachImuInterval(t0, t1, [&](size_t i, double dt) {
    const Eigen::Vector3d w = 0.5 * (imu_[i].angular_velocity + imu_[i + 1].angular_velocity) - gyro_bias_;
    R = R * expSO3(w * dt);
  });
  return R;
}

void Odometry::deskewScan(std::vector<LidarPoint>& pts, const LidarScan& scan,
                          const Eigen::Matrix<double, 6, 1>& twist, SweepRotation rotation) const {
  if (!p_.deskew || scan.sweep_duration <= 0) return;
  // Body motion over the sweep: the twist's, with the rotation from the gyro when it is fast.
  const double sweep = scan.sweep_duration;
  Eigen::Isometry3d d = expSO3xR3(twist * sweep);
  if (rotation == SweepRotation::FromGyro) {
    const double t0 = utimeToSeconds(scan.utime);
    d.linear() = integrateGyro(t0, t0 + sweep);
  }
  deskew(pts, scan.T_body_lidar, d, sweep);
}

Features Odometry::bodyFeatures(const std::vector<LidarPoint>& pts, const LidarScan& scan) const {
  Features f = extractFeatures(pts, scan.num_rings, p_.features, p_.threads);
  const Eigen::Matrix3f R_body_lidar = scan.T_body_lidar.linear().cast<float>();
  const Eigen::Vector3f t_body_lidar = scan.T_body_lidar.translation().cast<float>();
  for (auto& x : f.edges) x = R_body_lidar * x + t_body_lidar;
  for (auto& x : f.planes) x = R_body_lidar * x + t_body_lidar;
  f.edges = voxelDownsample(f.edges, p_.scan_edge_voxel_m);
  f.planes = voxelDownsample(f.planes, p_.scan_plane_voxel_m);
  return f;
}

void Odometry::bootstrap(const LidarScan& first, const LidarScan& second) {
  // The second scan registered against the first gives the body motion between them: the
  // initial twist (and velocity), taken whole since there is no earlier estimate to blend
  // with. Two passes: de-skewed for rotation only (the gyro with a fast IMU, nothing
  // otherwise), then again with the motion found (the first pass comes out ~6 % short on KITTI,
  // both clouds smeared by the car's 1.2 m per sweep).
  const double dt = utimeToSeconds(second.utime - first.utime);
  if (dt <= 0 || dt > kBootstrapMaxGapS) return;
  const bool fast = imuFast();
  Eigen::Isometry3d T_init = T_odom_body_;
  if (fast)
    T_init.linear() = T_odom_body_.linear() * integrateGyro(utimeToSeconds(first.utime), utimeToSeconds(second.utime));
  Eigen::Matrix<double, 6, 1> twist = Eigen::Matrix<double, 6, 1>::Zero();
  for (int pass = 0; pass < 2; ++pass) {
    auto deskewed = [&](const LidarScan& s) {
      std::vector<LidarPoint> pts = s.points;
      deskewScan(pts, s, twist, fast ? SweepRotation::FromGyro : SweepRotation::FromTwist);
      return bodyFeatures(pts, s);
    };
    const Features f0 = deskewed(first), f1 = deskewed(second);
    LocalMap map(1, p_.map_edge_voxel_m, p_.map_plane_voxel_m);
    map.add(-1, T_odom_body_, f0.edges, f0.planes);
    const RegistrationResult r = registerScan(f1, map, T_init, p_.registration);
    if (r.edges_used + r.planes_used < p_.lost_below_correspondences) return;  // too little overlap: start from rest
    twist = logSO3xR3(T_odom_body_.inverse() * r.T) / dt;
    if (twist.head<3>().norm() > p_.bootstrap_max_speed_mps || twist.tail<3>().norm() > p_.bootstrap_max_rate_radps)
      return;  // the match has failed: start from rest
    T_init = r.T;
  }
  twist_body_ = twist;
  v_odom_ = T_odom_body_.linear() * twist_body_.head<3>();
}

void Odometry::updateGyroBias(const Preintegration& pre, const Eigen::Matrix3d& dR_matched,
                              const Eigen::Matrix3d& match_cov) {
  // A Kalman update of the bias alone (loosely coupled): the matched rotation increment is the
  // measurement, the pre-integrated one corrected to first order its model (Forster eq. (44)):
  //   r = Log(dR(bg)^T dR_matched) = J_bg dbg + noise,
  // noise = the pre-integration's rotation covariance + the matching covariance of this pose
  // and, as much again, of the previous one (3e-4 rad floor: matching errors are correlated
  // through the map, the Hessian is optimistic). Random walk between scans; an innovation
  // beyond the 99.9 % chi-square gate (a bad match) is not used; 20 in a row reset the
  // covariance to the prior.
  const double dt = pre.dt();
  P_gyro_bias_ += Eigen::Matrix3d::Identity() * p_.gyro_bias_walk * p_.gyro_bias_walk * dt;
  const Eigen::Vector3d r = logSO3(pre.dR().transpose() * dR_matched);
  const Eigen::Matrix3d& H = pre.dRdBg();
  const Eigen::Matrix3d Rm = pre.covariance().topLeftCorner<3, 3>() + 2 * match_cov +
                             Eigen::Matrix3d::Identity() * kMatchRotationFloorVar;
  const Eigen::Matrix3d S = H * P_gyro_bias_ * H.transpose() + Rm;
  const Eigen::Matrix3d Sinv = S.inverse();
  if (r.dot(Sinv * r) > kChi2Gate3Dof999) {
    // Many rejections in a row: the bias has moved more than its model allows (a temperature
    // step, an overconfident static start); start again from the prior.
    if (++bias_rejections_ >= kBiasResetAfterRejections) {
      P_gyro_bias_ = Eigen::Matrix3d::Identity() * p_.gyro_bias_sigma * p_.gyro_bias_sigma;
      bias_rejections_ = 0;
    }
    return;
  }
  bias_rejections_ = 0;
  const Eigen::Matrix3d K = P_gyro_bias_ * H.transpose() * Sinv;
  gyro_bias_ += K * r;
  P_gyro_bias_ = (Eigen::Matrix3d::Identity() - K * H) * P_gyro_bias_;
  P_gyro_bias_ = 0.5 * (P_gyro_bias_ + P_gyro_bias_.transpose());
}

Result Odometry::process(LidarScan& scan) {
  Result res;
  {
    ScopedTimer total(&res.total_ms);
    processStages(scan, res);
  }
  return res;
}

void Odometry::processStages(LidarScan& scan, Result& res) {
  if (restored_ && have_prev_) {
    const double gap = utimeToSeconds(scan.utime - utime_prev_);
    if (gap > p_.max_gap_s)
      throw GapTooLong("the first scan after the restart (at " + std::to_string(scan.utime) + " us) comes " +
                       std::to_string(gap) + " s after the last one the checkpoint holds, more than odometry.max_gap_s (" +
                       std::to_string(p_.max_gap_s) + " s): the odometry cannot continue in the same frame");
  }
  const bool after_restart = std::exchange(restored_, false);
  res.utime = scan.utime;
  const bool fast = imuFast();
  const Prediction pred = predict(scan, fast, res, after_restart);
  // The elevation correction (a previous run's, or this one's once confident) goes first: it is a
  // property of the beams, about the LiDAR's origin at each point's own time.
  if (elevation_.applied() != 0) {
    ScopedTimer t(&res.elevation_raise_ms);
    raiseElevation(scan.points, elevation_.applied());
  }
  {
    // De-skew every point to the sweep start, in the LiDAR frame at that time (in place: the
    // pending scan is dropped after this).
    ScopedTimer t(&res.deskew_ms);
    if (fast) {
      Eigen::Matrix<double, 6, 1> twist = Eigen::Matrix<double, 6, 1>::Zero();
      twist.head<3>() = pred.T_odom_body.linear().transpose() * pred.v_odom;
      deskewScan(scan.points, scan, twist, SweepRotation::FromGyro);
    } else {
      deskewScan(scan.points, scan, twist_body_, SweepRotation::FromTwist);  // zero until the bootstrap or the first match
    }
  }
  Features f;
  {
    ScopedTimer t(&res.features_ms);
    f = bodyFeatures(scan.points, scan);
    res.edges = static_cast<int>(f.edges.size());
    res.planes = static_cast<int>(f.planes.size());
  }
  Eigen::Isometry3d T = pred.T_odom_body;
  {
    ScopedTimer t(&res.registration_ms);
    T = match(f, pred.T_odom_body, res);
  }
  res.prediction_error_rad = rotationAngle(pred.T_odom_body.linear().transpose() * T.linear());
  if (pred.preintegration && p_.estimate_gyro_bias && res.health != OdometryHealth::Lost && !res.degenerate)
    updateGyroBias(*pred.preintegration, T_odom_body_.linear().transpose() * T.linear(),
                   res.covariance.bottomRightCorner<3, 3>());
  res.gyro_bias = gyro_bias_;
  updateState(T, pred, scan.utime, res);
  if (isKeyframe(T, scan.utime)) addKeyframe(scan, f, res);
}

std::optional<WheelVelocity> Odometry::wheelAt(int64_t utime) const {
  if (!p_.use_wheel) return std::nullopt;
  const WheelOdom* best = nullptr;
  for (const auto& w : wheel_)
    if (!best || std::llabs(w.utime - utime) < std::llabs(best->utime - utime)) best = &w;
  if (!best || std::llabs(best->utime - utime) > secondsToUtime(p_.wheel_max_age_s)) return std::nullopt;
  WheelVelocity wv;
  wv.v_body = best->linear_velocity;
  for (int i = 0; i < 3; ++i) wv.sigma[i] = std::sqrt(std::max(best->velocity_variance[i], kMinWheelVariance));
  return wv;
}

bool Odometry::imuCovers(int64_t t0, int64_t t1) const {
  if (imu_.empty() || imu_.front().utime > t0 || imu_.back().utime < t1) return false;
  for (size_t i = 0; i + 1 < imu_.size(); ++i) {
    if (imu_[i + 1].utime < t0 || imu_[i].utime > t1) continue;
    if (imu_[i + 1].utime - imu_[i].utime > kMaxImuHoleUs) return false;
  }
  return true;
}

Odometry::Prediction Odometry::predict(const LidarScan& scan, bool fast, Result& res, bool after_restart) const {
  // T_odom_body at the sweep start: the IMU pre-integration (fused with the wheels) with a fast
  // IMU, else the constant-velocity model on the body twist.
  Prediction pred;
  pred.T_odom_body = T_odom_body_;
  pred.v_odom = v_odom_;
  pred.dt_s = have_prev_ ? utimeToSeconds(scan.utime - utime_prev_) : 0.0;
  if (!have_prev_ || pred.dt_s <= 0) return pred;
  if (!fast) {
    pred.T_odom_body = T_odom_body_ * expSO3xR3(twist_body_ * pred.dt_s);
    return pred;
  }
  if (after_restart && !imuCovers(utime_prev_, scan.utime)) {
    // The process was down: the IMU of the gap never arrived. The motion model bridges it, with the
    // last scan's velocity and rate; the matching against the restored local map corrects it.
    Eigen::Matrix<double, 6, 1> twist;
    twist << T_odom_body_.linear().transpose() * v_odom_, w_body_;
    pred.T_odom_body = T_odom_body_ * expSO3xR3(twist * pred.dt_s);
    pred.v_odom = pred.T_odom_body.linear() * twist.head<3>();
    res.bridged_gap_s = pred.dt_s;
    return pred;
  }
  Preintegration& pre = pred.preintegration.emplace(gyro_bias_, accel_bias_, p_.imu_noise);
  forEachImuInterval(utimeToSeconds(utime_prev_), utimeToSeconds(scan.utime), [&](size_t i, double dt) {
    pre.integrate(0.5 * (imu_[i].angular_velocity + imu_[i + 1].angular_velocity),
                  0.5 * (imu_[i].specific_force + imu_[i + 1].specific_force), dt);
  });
  const PredictionResult pr = predictState(T_odom_body_.linear(), T_odom_body_.translation(), v_odom_, pre,
                                           gravity_mps2_, wheelAt(scan.utime));
  pred.T_odom_body.linear() = Eigen::Quaterniond(pr.R).normalized().toRotationMatrix();
  pred.T_odom_body.translation() = pr.p;
  pred.v_odom = pr.v;
  res.imu_prediction = true;
  res.wheel_prediction = pr.used_wheel;
  return pred;
}

Eigen::Isometry3d Odometry::match(const Features& f, const Eigen::Isometry3d& T_pred, Result& res) const {
  if (map_.empty()) return T_pred;
  const RegistrationResult r = registerScan(f, map_, T_pred, p_.registration);
  res.degenerate = r.degenerate;
  res.covariance = r.covariance;
  res.rms_residual_m = r.rms_residual_m;
  res.search_ms = r.search_ms;
  res.solve_ms = r.solve_ms;
  const bool lost = r.edges_used + r.planes_used < p_.lost_below_correspondences;
  res.health = lost ? OdometryHealth::Lost : r.degenerate ? OdometryHealth::Degraded : OdometryHealth::Ok;
  return lost ? T_pred : r.T;
}

void Odometry::updateState(const Eigen::Isometry3d& T, const Prediction& pred, int64_t utime, Result& res) {
  // Loosely coupled: the matched pose is final, the IMU only predicts. The de-skewing uses
  // these velocities and a wrong velocity shifts the de-skewed cloud, which the matching then
  // moves the pose against: taking the whole correction into the velocity closes a loop of
  // gain -1 (an oscillation that grows). A fraction `velocity_gain` < 1 of it makes the loop
  // contract (a complementary filter of prediction and matching).
  const double dt = pred.dt_s;
  if (have_prev_ && dt > 0) {
    const double k = p_.velocity_gain;
    if (res.imu_prediction) {
      v_odom_ = pred.v_odom + k * (T.translation() - pred.T_odom_body.translation()) / dt;
    } else {
      twist_body_ += k * logSO3xR3(pred.T_odom_body.inverse() * T) / dt;
      v_odom_ = T.linear() * twist_body_.head<3>();
    }
    res.w_body = res.imu_prediction ? logSO3((T_odom_body_.inverse() * T).linear()) / dt
                                    : Eigen::Vector3d(twist_body_.tail<3>());
    w_body_ = res.w_body;
  }
  res.v_body = T.linear().transpose() * v_odom_;
  T_odom_body_ = T;
  utime_prev_ = utime;
  have_prev_ = true;
  res.T_odom_body = T;
}

bool Odometry::isKeyframe(const Eigen::Isometry3d& T_odom_body, int64_t utime) const {
  const Eigen::Isometry3d d = T_odom_last_keyframe_.inverse() * T_odom_body;
  return next_keyframe_id_ == 0 || d.translation().norm() > p_.keyframe_distance_m ||
         rotationAngle(d.linear()) > p_.keyframe_angle_deg * M_PI / 180 ||
         utimeToSeconds(utime - utime_last_keyframe_) > p_.keyframe_time_s;
}

void Odometry::addKeyframe(const LidarScan& scan, const Features& f, Result& res) {
  const Eigen::Isometry3d& T = res.T_odom_body;
  // The elevation self-calibration before the local map takes the keyframe: when it applies a
  // new correction, the map's trees are built once, after the correction, not also before it.
  double change = 0;
  bool apply = false;
  if (p_.elevation.enabled) {
    ScopedTimer tk(&res.keyframe_ms), te(&res.elevation_ms);
    res.elevation_pair =
        elevation_.addKeyframe(next_keyframe_id_, T * scan.T_body_lidar, scan.points, scan.num_rings);
    apply = elevation_.shouldApply(scan.utime, &change);
  }
  {
    ScopedTimer t(&res.map_ms);
    map_.add(next_keyframe_id_, T, f.edges, f.planes, !apply);
  }
  if (apply) {
    {
      // The local map's frames (this keyframe's too) were made with the old correction: each is
      // raised by the change about the LiDAR of its own keyframe, so that old and new points
      // agree. (The kept poses cover the map: keep_keyframes >= map_keyframes; a frame restored
      // from a checkpoint before this process's keyframes has none and stays, for the few
      // keyframes it is still in the map.)
      ScopedTimer tk(&res.keyframe_ms), te(&res.elevation_ms);
      map_.correct([&](int64_t id, std::vector<Eigen::Vector3f>& pts) {
        const auto T_odom_lidar = elevation_.poseOf(id);
        if (!T_odom_lidar) return;
        const Eigen::Isometry3f T = T_odom_lidar->cast<float>(), Ti = T.inverse();
        for (auto& q : pts) q = Ti * q;
        raiseElevation(pts, change);
        for (auto& q : pts) q = T * q;
      });
    }
    ScopedTimer t(&res.map_ms);
    map_.rebuild();
    res.elevation_applied = true;
    res.elevation_change_rad = change;
  }
  ScopedTimer t(&res.keyframe_ms);
  Keyframe kf;
  kf.id = next_keyframe_id_++;
  kf.utime = scan.utime;
  kf.T_odom_body = T;
  kf.rel_covariance = res.covariance;
  std::vector<Eigen::Vector3f> cloud;
  cloud.reserve(scan.points.size());
  const Eigen::Matrix3f R_body_lidar = scan.T_body_lidar.linear().cast<float>();
  const Eigen::Vector3f t_body_lidar = scan.T_body_lidar.translation().cast<float>();
  for (const auto& q : scan.points) cloud.push_back(R_body_lidar * Eigen::Vector3f(q.x, q.y, q.z) + t_body_lidar);
  kf.cloud = voxelDownsample(cloud, p_.keyframe_cloud_voxel_m);
  res.keyframe = std::move(kf);
  T_odom_last_keyframe_ = T;
  utime_last_keyframe_ = scan.utime;
}

namespace {
// Format of Odometry::save (its payload version in the odometry node's checkpoint):
//   uint8 initialised, have_prev, bootstrapped; float64 gravity; gyro bias, accel bias (3 float64
//   each), gyro bias covariance (9), int32 bias rejections; T_odom_body (12), body twist (6),
//   velocity (3), body rate (3), int64 previous scan time; T_odom_last_keyframe (12), int64 its
//   time, int64 next keyframe id; the IMU, wheel and pending scan buffers (count + items,
//   common/state_io.hpp); the local map's keyframe ids, newest first (count + int64 each).
constexpr size_t kMinImuBytes = 8 + 8 + 48 + 1, kMinWheelBytes = 8 + 8 + 96, kMinScanBytes = 8 + 8 + 4 + 4 + 96 + 8;
}  // namespace

void Odometry::save(ByteWriter& w) const {
  w.put(static_cast<uint8_t>(initialised_)), w.put(static_cast<uint8_t>(have_prev_)), w.put(static_cast<uint8_t>(bootstrapped_));
  w.put(gravity_mps2_);
  state::put(w, gyro_bias_), state::put(w, accel_bias_), state::put(w, P_gyro_bias_);
  w.put(static_cast<int32_t>(bias_rejections_));
  state::put(w, T_odom_body_), state::put(w, twist_body_), state::put(w, v_odom_), state::put(w, w_body_);
  w.put(utime_prev_);
  state::put(w, T_odom_last_keyframe_);
  w.put(utime_last_keyframe_), w.put(next_keyframe_id_);
  state::putAll(w, imu_, [](ByteWriter& o, const ImuSample& x) { state::put(o, x); });
  state::putAll(w, wheel_, [](ByteWriter& o, const WheelOdom& x) { state::put(o, x); });
  state::putAll(w, pending_, [](ByteWriter& o, const LidarScan& x) { state::put(o, x); });
  state::putAll(w, map_.frames(), [](ByteWriter& o, const LocalMapFrame& f) { o.put(f.id); });
  // Only when estimating: a checkpoint is tied to its configuration (the odometry section).
  if (p_.elevation.enabled) elevation_.save(w);
}

void Odometry::restore(ByteReader& r, const std::function<LocalMapFrame(int64_t)>& frame) {
  initialised_ = r.get<uint8_t>("the initialised flag") != 0;
  have_prev_ = r.get<uint8_t>("the previous-scan flag") != 0;
  bootstrapped_ = r.get<uint8_t>("the bootstrap flag") != 0;
  gravity_mps2_ = r.get<double>("the gravity magnitude");
  gyro_bias_ = state::get<Eigen::Vector3d>(r, "the gyro bias");
  accel_bias_ = state::get<Eigen::Vector3d>(r, "the accelerometer bias");
  P_gyro_bias_ = state::get<Eigen::Matrix3d>(r, "the gyro bias covariance");
  bias_rejections_ = r.get<int32_t>("the bias rejections");
  T_odom_body_ = state::getIsometry(r, "the pose");
  twist_body_ = state::get<Eigen::Matrix<double, 6, 1>>(r, "the body twist");
  v_odom_ = state::get<Eigen::Vector3d>(r, "the velocity");
  w_body_ = state::get<Eigen::Vector3d>(r, "the body rate");
  utime_prev_ = r.get<int64_t>("the previous scan's time");
  T_odom_last_keyframe_ = state::getIsometry(r, "the last keyframe's pose");
  utime_last_keyframe_ = r.get<int64_t>("the last keyframe's time");
  next_keyframe_id_ = r.get<int64_t>("the next keyframe id");
  state::getAll(r, kMinImuBytes, "the IMU buffer", imu_, [](ByteReader& i) { return state::getImu(i); });
  state::getAll(r, kMinWheelBytes, "the wheel buffer", wheel_, [](ByteReader& i) { return state::getWheel(i); });
  state::getAll(r, kMinScanBytes, "the pending scans", pending_, [](ByteReader& i) { return state::getScan(i); });
  std::vector<int64_t> ids;
  state::getAll(r, sizeof(int64_t), "the local map", ids, [](ByteReader& i) { return i.get<int64_t>("a keyframe id"); });
  if (p_.elevation.enabled) elevation_.restore(r);
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the odometry state");
  std::vector<LocalMapFrame> frames;
  for (const int64_t id : ids) frames.push_back(frame(id));
  map_.restore(std::move(frames));
  restored_ = true;
}

}  // namespace gcslam::odometry
