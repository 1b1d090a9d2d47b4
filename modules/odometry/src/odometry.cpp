#include "gcslam/odometry/odometry.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/time.hpp"

namespace gcslam::odometry {

Params Params::fromYaml(const config::Section& s) {
  Params p;
  s.get("imu_min_rate_hz", p.imu_min_rate_hz).get("init_duration_s", p.init_duration_s)
      .get("gyro_noise", p.imu_noise.gyro).get("accel_noise", p.imu_noise.accel).get("deskew", p.deskew)
      .get("threads", p.threads)
      .get("scan_plane_voxel_m", p.scan_plane_voxel_m).get("scan_edge_voxel_m", p.scan_edge_voxel_m)
      .get("map_keyframes", p.map_keyframes).get("map_edge_voxel_m", p.map_edge_voxel_m)
      .get("map_plane_voxel_m", p.map_plane_voxel_m).get("keyframe_distance_m", p.keyframe_distance_m)
      .get("keyframe_angle_deg", p.keyframe_angle_deg).get("keyframe_time_s", p.keyframe_time_s)
      .get("keyframe_cloud_voxel_m", p.keyframe_cloud_voxel_m).get("velocity_gain", p.velocity_gain)
      .get("use_wheel", p.use_wheel).get("gyro_bias_sigma", p.gyro_bias_sigma)
      .get("gyro_bias_walk", p.gyro_bias_walk).get("estimate_gyro_bias", p.estimate_gyro_bias);
  const auto f = s.sub("features");
  f.get("sectors", p.features.sectors).get("edges_per_sector", p.features.edges_per_sector)
      .get("edge_threshold", p.features.edge_threshold).get("plane_threshold", p.features.plane_threshold)
      .get("occlusion_jump_m", p.features.occlusion_jump_m).get("parallel_ratio", p.features.parallel_ratio)
      .get("reject_silhouettes", p.features.reject_silhouettes)
      .get("min_range_m", p.features.min_range_m).get("max_range_m", p.features.max_range_m);
  f.checkNoUnknownKeys();
  const auto r = s.sub("registration");
  r.get("outer_iterations", p.registration.outer_iterations)
      .get("solver_iterations", p.registration.solver_iterations)
      .get("max_corr_dist_m", p.registration.max_corr_dist_m).get("huber_m", p.registration.huber_m)
      .get("degeneracy_eigen", p.registration.degeneracy_eigen)
      .get("residual_sigma_m", p.registration.residual_sigma_m)
      .get("line_ratio", p.registration.line_ratio).get("plane_ratio", p.registration.plane_ratio);
  r.checkNoUnknownKeys();
  s.checkNoUnknownKeys();
  if (p.velocity_gain <= 0 || p.velocity_gain > 1)
    throw config::ConfigError(s.path() + ".velocity_gain must be in (0, 1]");
  if (p.threads < 1) throw config::ConfigError(s.path() + ".threads must be >= 1");
  p.registration.threads = p.threads;
  if (p.map_keyframes < 1) throw config::ConfigError(s.path() + ".map_keyframes must be >= 1");
  if (p.gyro_bias_sigma <= 0 || p.gyro_bias_walk < 0)
    throw config::ConfigError(s.path() + ".gyro_bias_sigma must be > 0 and gyro_bias_walk >= 0");
  return p;
}

namespace {
// SE(3) exponential and logarithm with the (translation, rotation) split used here: translation
// linear in the twist (first order, fine over one sweep).
Eigen::Isometry3d twistExp(const Eigen::Matrix<double, 6, 1>& xi) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = expSO3(xi.tail<3>());
  T.translation() = xi.head<3>();
  return T;
}
Eigen::Matrix<double, 6, 1> twistLog(const Eigen::Isometry3d& T) {
  Eigen::Matrix<double, 6, 1> xi;
  xi.head<3>() = T.translation();
  xi.tail<3>() = logSO3(T.linear());
  return xi;
}
}  // namespace

void deskew(std::vector<LidarPoint>& pts, const Eigen::Isometry3d& T_bl, const Eigen::Isometry3d& d_sweep,
            double sweep, int knots) {
  // Body motion at fraction s of the sweep: exp(s log(d_sweep)), translation linear in s,
  // tabulated on `knots` + 1 knots; a point at time t moves into the LiDAR frame at the sweep
  // start: p_l0 = T_lb T_b0_bt T_bl p_lt.
  const Eigen::Isometry3d T_lb = T_bl.inverse();
  const Eigen::Vector3d w = logSO3(d_sweep.linear());
  std::vector<Eigen::Matrix3f> R(knots + 1);
  std::vector<Eigen::Vector3f> t(knots + 1);
  for (int k = 0; k <= knots; ++k) {
    const double s = double(k) / knots;
    Eigen::Isometry3d d = Eigen::Isometry3d::Identity();
    d.linear() = expSO3(s * w);
    d.translation() = s * d_sweep.translation();
    const Eigen::Isometry3d T = T_lb * d * T_bl;
    R[k] = T.linear().cast<float>();
    t[k] = T.translation().cast<float>();
  }
  const float scale = static_cast<float>(knots / sweep);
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
    : p_(p), map_(p.map_keyframes, p.map_edge_voxel_m, p.map_plane_voxel_m, p.threads) {}

bool Odometry::imuFast() const {
  if (imu_.size() < 3) return false;
  const double span = utimeToSeconds(imu_.back().utime - imu_.front().utime);
  return span > 0 && (imu_.size() - 1) / span >= p_.imu_min_rate_hz;
}

std::vector<Result> Odometry::addImu(const ImuSample& s) {
  if (!imu_.empty() && s.utime <= imu_.back().utime) return {};
  imu_.push_back(s);
  // Keep a few seconds: enough for initialisation and the longest gap between scans.
  while (imu_.size() > 2 && imu_.back().utime - imu_.front().utime > 5'000'000) imu_.pop_front();
  return drain(false, false);
}

std::vector<Result> Odometry::addWheel(const WheelOdom& w) {
  wheel_.push_back(w);
  while (wheel_.size() > 2 && wheel_.back().utime - wheel_.front().utime > 5'000'000) wheel_.pop_front();
  return {};
}

std::vector<Result> Odometry::addScan(LidarScan scan) {
  pending_.push_back(std::move(scan));
  return drain(true, false);
}

std::vector<Result> Odometry::flush() { return drain(false, true); }

std::vector<Result> Odometry::drain(bool force_older, bool force_all) {
  std::vector<Result> out;
  while (!pending_.empty()) {
    LidarScan& s = pending_.front();
    const int64_t end = s.utime + secondsToUtime(s.sweep_duration);
    const bool older = force_older && pending_.size() > 1;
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
  gravity_ = f.norm();
  const double roll = std::atan2(f.y(), f.z());
  const double pitch = std::atan2(-f.x(), std::hypot(f.y(), f.z()));
  // A static start also gives the gyro bias.
  const bool is_static = n >= 10 && w.norm() < 0.02 && std::sqrt(wvar) < 0.01 && std::sqrt(fvar) < 0.2;
  // Its uncertainty: the sample variance over n samples, or the turn-on prior otherwise.
  Pbg_ = Eigen::Matrix3d::Identity() * p_.gyro_bias_sigma * p_.gyro_bias_sigma;
  if (is_static) {
    bg_ = w;
    Pbg_ = Eigen::Matrix3d::Identity() * std::max(wvar / 3 / n, 1e-10);
  }
  T_.linear() = rotationYpr(0, pitch, roll);
}

Eigen::Matrix3d Odometry::integrateGyro(double t0, double t1) const {
  // Rotation from the body at t0 to the body at t1 from the buffered gyro samples.
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (size_t i = 0; i + 1 < imu_.size(); ++i) {
    const double a = utimeToSeconds(imu_[i].utime), b = utimeToSeconds(imu_[i + 1].utime);
    const double lo = std::max(a, t0), hi = std::min(b, t1);
    if (hi <= lo) continue;
    const Eigen::Vector3d w = 0.5 * (imu_[i].angular_velocity + imu_[i + 1].angular_velocity) - bg_;
    R = R * expSO3(w * (hi - lo));
  }
  return R;
}

void Odometry::deskewScan(std::vector<LidarPoint>& pts, const LidarScan& scan,
                          const Eigen::Matrix<double, 6, 1>& twist, bool fast) const {
  if (!p_.deskew || scan.sweep_duration <= 0) return;
  // Body motion over the sweep: the twist's, with the rotation from the gyro when it is fast.
  const double sweep = scan.sweep_duration;
  Eigen::Isometry3d d = twistExp(twist * sweep);
  if (fast) {
    const double t0 = utimeToSeconds(scan.utime);
    d.linear() = integrateGyro(t0, t0 + sweep);
  }
  deskew(pts, scan.T_body_lidar, d, sweep);
}

Features Odometry::bodyFeatures(const std::vector<LidarPoint>& pts, const LidarScan& scan) const {
  Features f = extractFeatures(pts, scan.num_rings, p_.features, p_.threads);
  const Eigen::Matrix3f Rbl = scan.T_body_lidar.linear().cast<float>();
  const Eigen::Vector3f tbl = scan.T_body_lidar.translation().cast<float>();
  for (auto& x : f.edges) x = Rbl * x + tbl;
  for (auto& x : f.planes) x = Rbl * x + tbl;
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
  if (dt <= 0 || dt > 1.0) return;
  const bool fast = imuFast();
  Eigen::Isometry3d init = T_;
  if (fast) init.linear() = T_.linear() * integrateGyro(utimeToSeconds(first.utime), utimeToSeconds(second.utime));
  Eigen::Matrix<double, 6, 1> twist = Eigen::Matrix<double, 6, 1>::Zero();
  for (int pass = 0; pass < 2; ++pass) {
    auto deskewed = [&](const LidarScan& s) {
      std::vector<LidarPoint> pts = s.points;
      deskewScan(pts, s, twist, fast);
      return bodyFeatures(pts, s);
    };
    const Features f0 = deskewed(first), f1 = deskewed(second);
    LocalMap map(1, p_.map_edge_voxel_m, p_.map_plane_voxel_m);
    map.add(T_, f0.edges, f0.planes);
    const RegistrationResult r = registerScan(f1, map, init, p_.registration);
    if (r.edges_used + r.planes_used < 50) return;  // too little overlap: start from rest
    twist = twistLog(T_.inverse() * r.T) / dt;
    // Beyond any ground vehicle (250 km/h, 5 rad/s) the match has failed: start from rest.
    if (twist.head<3>().norm() > 70 || twist.tail<3>().norm() > 5) return;
    init = r.T;
  }
  twist_ = twist;
  v_ = T_.linear() * twist_.head<3>();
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
  Pbg_ += Eigen::Matrix3d::Identity() * p_.gyro_bias_walk * p_.gyro_bias_walk * dt;
  const Eigen::Vector3d r = logSO3(pre.dR().transpose() * dR_matched);
  const Eigen::Matrix3d& H = pre.dRdBg();
  const Eigen::Matrix3d Rm = pre.covariance().topLeftCorner<3, 3>() + 2 * match_cov +
                             Eigen::Matrix3d::Identity() * 9e-8;
  const Eigen::Matrix3d S = H * Pbg_ * H.transpose() + Rm;
  const Eigen::Matrix3d Sinv = S.inverse();
  if (r.dot(Sinv * r) > 16.27) {
    // Many rejections in a row: the bias has moved more than its model allows (a temperature
    // step, an overconfident static start); start again from the prior.
    if (++bias_rejections_ >= 20) {
      Pbg_ = Eigen::Matrix3d::Identity() * p_.gyro_bias_sigma * p_.gyro_bias_sigma;
      bias_rejections_ = 0;
    }
    return;
  }
  bias_rejections_ = 0;
  const Eigen::Matrix3d K = Pbg_ * H.transpose() * Sinv;
  bg_ += K * r;
  Pbg_ = (Eigen::Matrix3d::Identity() - K * H) * Pbg_;
  Pbg_ = 0.5 * (Pbg_ + Pbg_.transpose());
}

Result Odometry::process(LidarScan& scan) {
  const auto t_start = std::chrono::steady_clock::now();
  Result res;
  res.utime = scan.utime;
  const double t_cur = utimeToSeconds(scan.utime);
  const bool fast = imuFast();
  // 1. Prediction of T_odom_body at the sweep start.
  Eigen::Isometry3d T_pred = T_;
  Eigen::Vector3d v_pred = v_;
  const double dt = have_prev_ ? utimeToSeconds(scan.utime - t_prev_) : 0.0;
  std::optional<Preintegration> pre_opt;
  if (have_prev_ && fast && dt > 0) {
    Preintegration& pre = pre_opt.emplace(bg_, ba_, p_.imu_noise);
    const double t_prev = utimeToSeconds(t_prev_);
    for (size_t i = 0; i + 1 < imu_.size(); ++i) {
      const double a = utimeToSeconds(imu_[i].utime), b = utimeToSeconds(imu_[i + 1].utime);
      const double lo = std::max(a, t_prev), hi = std::min(b, t_cur);
      if (hi <= lo) continue;
      pre.integrate(0.5 * (imu_[i].angular_velocity + imu_[i + 1].angular_velocity),
                    0.5 * (imu_[i].specific_force + imu_[i + 1].specific_force), hi - lo);
    }
    // Wheel odometry at this scan (the nearest sample within 0.1 s), if any.
    std::optional<WheelVelocity> wheel;
    if (p_.use_wheel) {
      const WheelOdom* best = nullptr;
      for (const auto& w : wheel_)
        if (!best || std::llabs(w.utime - scan.utime) < std::llabs(best->utime - scan.utime)) best = &w;
      if (best && std::llabs(best->utime - scan.utime) <= 100000) {
        WheelVelocity wv;
        wv.v_body = best->linear_velocity;
        for (int i = 0; i < 3; ++i) wv.sigma[i] = std::sqrt(std::max(best->velocity_variance[i], 1e-6));
        wheel = wv;
      }
    }
    const PredictionResult pr = predictState(T_.linear(), T_.translation(), v_, pre, gravity_, wheel);
    T_pred.linear() = Eigen::Quaterniond(pr.R).normalized().toRotationMatrix();
    T_pred.translation() = pr.p;
    v_pred = pr.v;
    res.imu_prediction = true;
    res.wheel_prediction = pr.used_wheel;
  } else if (have_prev_ && dt > 0) {
    // Constant velocity: the body twist estimated so far, over this interval.
    T_pred = T_ * twistExp(twist_ * dt);
  }
  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point a) { return std::chrono::duration<double, std::milli>(Clock::now() - a).count(); };
  auto t_stage = Clock::now();
  // 2. De-skew every point to the sweep start, in the LiDAR frame at that time.
  const Eigen::Isometry3d& T_bl = scan.T_body_lidar;
  std::vector<LidarPoint>& pts = scan.points;  // the pending scan is dropped after this
  if (fast) {
    Eigen::Matrix<double, 6, 1> twist = Eigen::Matrix<double, 6, 1>::Zero();
    twist.head<3>() = T_pred.linear().transpose() * v_pred;
    deskewScan(pts, scan, twist, true);
  } else {
    deskewScan(pts, scan, twist_, false);  // zero until the bootstrap or the first match
  }
  res.deskew_ms = ms(t_stage);
  t_stage = Clock::now();
  // 3. Features, moved into the body frame.
  const Features f = bodyFeatures(pts, scan);
  res.edges = static_cast<int>(f.edges.size());
  res.planes = static_cast<int>(f.planes.size());
  res.features_ms = ms(t_stage);
  t_stage = Clock::now();
  // 4. Scan-to-map matching from the prediction.
  Eigen::Isometry3d T = T_pred;
  if (!map_.empty()) {
    const RegistrationResult r = registerScan(f, map_, T_pred, p_.registration);
    T = r.T;
    res.degenerate = r.degenerate;
    res.covariance = r.covariance;
    res.rms_residual_m = r.rms_residual_m;
    res.search_ms = r.search_ms;
    res.solve_ms = r.solve_ms;
    res.health = r.edges_used + r.planes_used < 50 ? Health::Lost : r.degenerate ? Health::Degraded : Health::Ok;
    if (res.health == Health::Lost) T = T_pred;
  }
  res.registration_ms = ms(t_stage);
  // 4b. Gyro bias from the matched rotation (see updateGyroBias).
  if (pre_opt && p_.estimate_gyro_bias && res.health != Health::Lost && !res.degenerate)
    updateGyroBias(*pre_opt, T_.linear().transpose() * T.linear(), res.covariance.bottomRightCorner<3, 3>());
  res.gyro_bias = bg_;
  // 5. State update (loosely coupled: the matched pose is final, the IMU only predicts).
  // The de-skewing uses these velocities and a wrong velocity shifts the de-skewed cloud, which
  // the matching then moves the pose against: taking the whole correction into the velocity
  // closes a loop of gain -1 (an oscillation that grows). A fraction `velocity_gain` < 1 of it
  // makes the loop contract (a complementary filter of prediction and matching).
  if (have_prev_ && dt > 0) {
    const double k = p_.velocity_gain;
    if (res.imu_prediction) {
      v_ = v_pred + k * (T.translation() - T_pred.translation()) / dt;
    } else {
      twist_ += k * twistLog(T_pred.inverse() * T) / dt;
      v_ = T.linear() * twist_.head<3>();
    }
    res.w_body = res.imu_prediction ? logSO3((T_.inverse() * T).linear()) / dt : Eigen::Vector3d(twist_.tail<3>());
  }
  res.v_body = T.linear().transpose() * v_;
  T_ = T;
  t_prev_ = scan.utime;
  have_prev_ = true;
  res.T_odom_body = T;
  // 6. Keyframe.
  const Eigen::Isometry3d d = T_last_kf_.inverse() * T;
  const bool first = next_kf_id_ == 0;
  if (first || d.translation().norm() > p_.keyframe_distance_m ||
      rotationAngle(d.linear()) > p_.keyframe_angle_deg * M_PI / 180 ||
      utimeToSeconds(scan.utime - t_last_kf_) > p_.keyframe_time_s) {
    t_stage = Clock::now();
    map_.add(T, f.edges, f.planes);
    res.map_ms = ms(t_stage);
    t_stage = Clock::now();
    Keyframe kf;
    kf.id = next_kf_id_++;
    kf.utime = scan.utime;
    kf.T_odom_body = T;
    kf.rel_covariance = res.covariance;
    std::vector<Eigen::Vector3f> cloud;
    cloud.reserve(pts.size());
    const Eigen::Matrix3f Rbl = T_bl.linear().cast<float>();
    const Eigen::Vector3f tbl = T_bl.translation().cast<float>();
    for (const auto& q : pts) cloud.push_back(Rbl * Eigen::Vector3f(q.x, q.y, q.z) + tbl);
    kf.cloud = voxelDownsample(cloud, p_.keyframe_cloud_voxel_m);
    res.keyframe = std::move(kf);
    res.keyframe_ms = ms(t_stage);
    T_last_kf_ = T;
    t_last_kf_ = scan.utime;
  }
  res.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

}  // namespace gcslam::odometry
