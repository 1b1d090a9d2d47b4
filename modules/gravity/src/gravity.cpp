#include "gcslam/gravity/gravity.hpp"

#include "gcslam/common/state_io.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "gcslam/common/so3.hpp"
#include "gcslam/common/time.hpp"

namespace gcslam::gravity {

namespace {

constexpr int64_t kMatchOdometryWithinUs = 1000;  ///< [us] the keyframe's own odometry pose
constexpr int kMinPoses = 4;                       ///< 3 per pose against 9 unknowns, plus one
constexpr double kBufferMarginS = 1.0;             ///< [s] kept beyond the longest window
/// Consecutive IMU samples of a window further apart than this: a hole (a restart, a dropout)
/// the force integral cannot cross; the window is refused. KITTI's OXTS comes at 10 Hz.
constexpr int64_t kMaxImuHoleUs = 500'000;          ///< [us]

std::string fmt(double v) {
  std::ostringstream ss;
  ss.precision(3);
  ss << v;
  return ss.str();
}

/// IMU sample at time t [us] by linear interpolation; the samples must bracket t.
ImuSample interpolate(const std::deque<ImuSample>& imu, int64_t t) {
  auto it = std::lower_bound(imu.begin(), imu.end(), t,
                             [](const ImuSample& s, int64_t u) { return s.utime < u; });
  if (it == imu.end()) return imu.back();
  if (it->utime == t || it == imu.begin()) return *it;
  const ImuSample& b = *it;
  const ImuSample& a = *(it - 1);
  const double f = static_cast<double>(t - a.utime) / static_cast<double>(b.utime - a.utime);
  ImuSample s;
  s.utime = t;
  s.angular_velocity = (1 - f) * a.angular_velocity + f * b.angular_velocity;
  s.specific_force = (1 - f) * a.specific_force + f * b.specific_force;
  return s;
}

constexpr double kChi2Gate3Dof999 = 16.27;  ///< 99.9 % quantile of chi-square, 3 DoF

/// The gyro integrated (bias removed) from t0 over a grid of times: R[i] = R_body(t0)_body(t_i)
/// and the Jacobian of the last one with respect to the bias (Forster et al. 2017, appendix B):
/// R_end(b + d) ~ R_end(b) Exp(dR_db d).
struct GyroTrack {
  std::vector<int64_t> times;   ///< [us] t0 ... t1
  std::vector<ImuSample> imu;   ///< the IMU interpolated at each time
  std::vector<Eigen::Matrix3d> R;
  Eigen::Matrix3d dR_db = Eigen::Matrix3d::Zero();
};

GyroTrack integrateGyro(const std::deque<ImuSample>& imu, std::vector<int64_t> times, const Eigen::Vector3d& bias) {
  const int64_t t0 = times.front(), t1 = times.back();
  for (const auto& s : imu)
    if (s.utime > t0 && s.utime < t1) times.push_back(s.utime);
  std::sort(times.begin(), times.end());
  times.erase(std::unique(times.begin(), times.end()), times.end());
  GyroTrack g;
  g.times = times;
  for (int64_t t : times) g.imu.push_back(interpolate(imu, t));
  g.R.assign(times.size(), Eigen::Matrix3d::Identity());
  for (size_t i = 1; i < times.size(); ++i) {
    const double dt = utimeToSeconds(times[i] - times[i - 1]);
    const Eigen::Vector3d w = 0.5 * (g.imu[i - 1].angular_velocity + g.imu[i].angular_velocity) - bias;
    const Eigen::Matrix3d dR = expSO3(w * dt);
    g.dR_db = dR.transpose() * g.dR_db - rightJacobianSO3(w * dt) * dt;
    g.R[i] = g.R[i - 1] * dR;
  }
  return g;
}

}  // namespace

Params Params::fromYaml(const config::Section& s) {
  Params p;
  s.get("min_window_s", p.min_window_s).get("max_window_s", p.max_window_s)
      .get("gravity_mps2", p.gravity_mps2).get("accel_noise", p.accel_noise)
      .get("gyro_noise", p.gyro_noise).get("gyro_bias_sigma", p.gyro_bias_sigma)
      .get("gyro_bias_walk", p.gyro_bias_walk).get("bias_horizon_s", p.bias_horizon_s)
      .get("odometry_rotation_sigma_rad", p.odometry_rotation_sigma_rad)
      .get("position_sigma_m", p.position_sigma_m).get("sigma_floor_rad", p.sigma_floor_rad)
      .get("sigma_ceiling_rad", p.sigma_ceiling_rad).get("max_norm_error_mps2", p.max_norm_error_mps2)
      .get("static_max_rate_radps", p.static_max_rate_radps)
      .get("static_max_displacement_m", p.static_max_displacement_m)
      .get("static_max_rotation_rad", p.static_max_rotation_rad)
      .get("static_max_force_spread_mps2", p.static_max_force_spread_mps2)
      .get("decorrelate_overlap", p.decorrelate_overlap);
  s.checkNoUnknownKeys();
  auto positive = [&](const char* key, double v) {
    if (!(v > 0)) throw config::ConfigError(s.path() + "." + key + " must be positive");
  };
  positive("min_window_s", p.min_window_s);
  positive("gravity_mps2", p.gravity_mps2);
  positive("accel_noise", p.accel_noise);
  positive("position_sigma_m", p.position_sigma_m);
  positive("sigma_floor_rad", p.sigma_floor_rad);
  positive("max_norm_error_mps2", p.max_norm_error_mps2);
  positive("gyro_noise", p.gyro_noise);
  positive("gyro_bias_sigma", p.gyro_bias_sigma);
  positive("bias_horizon_s", p.bias_horizon_s);
  positive("odometry_rotation_sigma_rad", p.odometry_rotation_sigma_rad);
  if (p.gyro_bias_walk < 0) throw config::ConfigError(s.path() + ".gyro_bias_walk must be >= 0");
  if (p.max_window_s < p.min_window_s)
    throw config::ConfigError(s.path() + ".max_window_s must be >= min_window_s");
  if (p.max_window_s > 3600) throw config::ConfigError(s.path() + ".max_window_s must be at most 3600 s");
  if (p.sigma_ceiling_rad <= p.sigma_floor_rad)
    throw config::ConfigError(s.path() + ".sigma_ceiling_rad must be above sigma_floor_rad");
  return p;
}

/// The samples of one window, all in the keyframe's body frame k.
struct Extractor::Window {
  struct Pose {
    int64_t utime;       ///< [us]
    double dt;           ///< [s] since the window start
    Eigen::Matrix3d R;   ///< R_k,body(t)
    Eigen::Vector3d p;   ///< [m] position in k
  };
  std::vector<Pose> poses;           ///< odometry poses, the keyframe's last
  std::vector<ImuSample> imu;        ///< raw samples inside the window
  int64_t t0 = 0, t1 = 0;            ///< [us]
};

Extractor::Extractor(const Params& p)
    : p_(p), P_bias_(Eigen::Matrix3d::Identity() * p.gyro_bias_sigma * p.gyro_bias_sigma) {}

void Extractor::updateBias(const Eigen::Vector3d& residual, const Eigen::Matrix3d& J, double sigma2) {
  // A Kalman update of the bias alone: residual = J d + noise (sigma2 per axis); innovations beyond the
  // 99.9 % gate (a bad odometry stretch) are not used.
  const Eigen::Matrix3d S = J * P_bias_ * J.transpose() + sigma2 * Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d Sinv = S.inverse();
  if (residual.dot(Sinv * residual) > kChi2Gate3Dof999) return;
  const Eigen::Matrix3d K = P_bias_ * J.transpose() * Sinv;
  gyro_bias_ += K * residual;
  P_bias_ = (Eigen::Matrix3d::Identity() - K * J) * P_bias_;
  P_bias_ = 0.5 * (P_bias_ + P_bias_.transpose());
}

void Extractor::updateBiasFromOdometry(int64_t utime) {
  if (bias_utime_ >= 0 && utimeToSeconds(utime - bias_utime_) < p_.bias_horizon_s) return;
  // The whole horizon, or at the start what there is of it (at least a third).
  if (imu_.empty()) return;
  const int64_t from = std::max(utime - secondsToUtime(p_.bias_horizon_s), imu_.front().utime);
  if (utimeToSeconds(utime - from) < p_.bias_horizon_s / 3) return;
  auto a = std::find_if(odometry_.begin(), odometry_.end(), [&](const OdometryPose& o) { return o.utime >= from; });
  auto b = std::find_if(odometry_.begin(), odometry_.end(), [&](const OdometryPose& o) {
    return std::llabs(o.utime - utime) <= kMatchOdometryWithinUs;
  });
  if (a == odometry_.end() || b == odometry_.end() || a >= b) return;
  const double dt = utimeToSeconds(b->utime - (bias_utime_ < 0 ? a->utime : bias_utime_));
  P_bias_ += Eigen::Matrix3d::Identity() * p_.gyro_bias_walk * p_.gyro_bias_walk * std::max(dt, 0.0);
  const GyroTrack g = integrateGyro(imu_, {a->utime, b->utime}, gyro_bias_);
  const Eigen::Matrix3d R_odo = a->T_odom_body.linear().transpose() * b->T_odom_body.linear();
  updateBias(logSO3(g.R.back().transpose() * R_odo), g.dR_db,
             p_.odometry_rotation_sigma_rad * p_.odometry_rotation_sigma_rad);
  bias_utime_ = b->utime;
}

Output Extractor::addImu(const ImuSample& s) {
  if (!imu_.empty() && s.utime <= imu_.back().utime) return {};
  imu_.push_back(s);
  return drain(Drain::Ready);
}

Output Extractor::addOdometry(const OdometryPose& pose) {
  if (!odometry_.empty() && pose.utime <= odometry_.back().utime) return {};
  odometry_.push_back(pose);
  return drain(Drain::Ready);
}

Output Extractor::addKeyframe(int64_t id, int64_t utime) {
  pending_.push_back({id, utime});
  return drain(Drain::Ready);
}

Output Extractor::flush() { return drain(Drain::All); }

Output Extractor::drain(Drain which) {
  Output out;
  while (!pending_.empty()) {
    const Pending kf = pending_.front();
    // Ready once the IMU has passed the keyframe and its own odometry pose is in.
    const bool imu_ready = !imu_.empty() && imu_.back().utime >= kf.utime;
    const bool odo_ready = !odometry_.empty() && odometry_.back().utime >= kf.utime - kMatchOdometryWithinUs;
    if (which == Drain::Ready && !(imu_ready && odo_ready)) break;
    std::string why;
    updateBiasFromOdometry(kf.utime);
    if (auto m = measure(kf, &why)) out.measurements.push_back(*m);
    else out.rejections.push_back({kf.id, kf.utime, why});
    last_keyframe_utime_ = kf.utime;
    pending_.pop_front();
  }
  trim();
  return out;
}

void Extractor::trim() {
  // Keep what the longest window of a keyframe still to come may need.
  const int64_t newest = std::max(imu_.empty() ? 0 : imu_.back().utime, odometry_.empty() ? 0 : odometry_.back().utime);
  const int64_t reach = secondsToUtime(std::max(p_.max_window_s, p_.bias_horizon_s) + kBufferMarginS);
  int64_t keep_from = newest - reach;
  if (!pending_.empty()) keep_from = std::min(keep_from, pending_.front().utime - reach);
  while (imu_.size() > 2 && imu_[1].utime < keep_from) imu_.pop_front();
  while (odometry_.size() > 2 && odometry_[1].utime < keep_from) odometry_.pop_front();
}

bool Extractor::gatherWindow(const Pending& kf, Window& w, std::string* why) const {
  // The keyframe's own odometry pose.
  auto k = std::find_if(odometry_.begin(), odometry_.end(), [&](const OdometryPose& o) {
    return std::llabs(o.utime - kf.utime) <= kMatchOdometryWithinUs;
  });
  if (k == odometry_.end()) {
    *why = "no odometry pose at the keyframe's time";
    return false;
  }
  if (imu_.empty() || imu_.back().utime < kf.utime) {
    *why = "the IMU does not reach the keyframe's time";
    return false;
  }
  // Window length: back to the previous keyframe, within [min_window_s, max_window_s]; it
  // cannot start before the IMU does.
  const double since_prev = last_keyframe_utime_ < 0 ? p_.min_window_s : utimeToSeconds(kf.utime - last_keyframe_utime_);
  const double length = std::clamp(since_prev, p_.min_window_s, p_.max_window_s);
  const int64_t start = std::max(kf.utime - secondsToUtime(length), imu_.front().utime);
  const Eigen::Isometry3d T_odom_k = k->T_odom_body;
  const Eigen::Matrix3d R_k_odom = T_odom_k.linear().transpose();
  for (auto it = odometry_.begin(); it != odometry_.end() && it <= k; ++it) {
    if (it->utime < start) continue;
    if (w.poses.empty()) w.t0 = it->utime;
    w.poses.push_back({it->utime, utimeToSeconds(it->utime - w.t0), R_k_odom * it->T_odom_body.linear(),
                       R_k_odom * (it->T_odom_body.translation() - T_odom_k.translation())});
  }
  w.t1 = k->utime;
  if (static_cast<int>(w.poses.size()) < kMinPoses) {
    *why = "only " + std::to_string(w.poses.size()) + " odometry poses in the window (at least " +
           std::to_string(kMinPoses) + ")";
    return false;
  }
  for (const auto& s : imu_)
    if (s.utime >= w.t0 && s.utime <= w.t1) w.imu.push_back(s);
  for (size_t i = 1; i < w.imu.size(); ++i)
    if (w.imu[i].utime - w.imu[i - 1].utime > kMaxImuHoleUs) {
      *why = "the IMU has a hole of " + std::to_string(utimeToSeconds(w.imu[i].utime - w.imu[i - 1].utime)) +
             " s in the window";
      return false;
    }
  return true;
}

/// Stage 1: R_kb(t) on a grid of every odometry pose and every IMU sample; a(t) = R_kb(t) f_b(t)
/// and its first and second integrals from t0 (trapezoid), the second read at the odometry poses.
struct Extractor::ForceIntegral {
  Eigen::Vector3d V = Eigen::Vector3d::Zero();  ///< [m/s] the first, over the whole window
  std::vector<Eigen::Vector3d> P_at_pose;       ///< [m] the second, at each odometry pose
};

std::optional<Extractor::ForceIntegral> Extractor::integrateForce(const Window& w) const {
  std::vector<int64_t> pose_times;
  for (const auto& ps : w.poses) pose_times.push_back(ps.utime);
  const GyroTrack track = integrateGyro(imu_, pose_times, gyro_bias_);
  const Eigen::Matrix3d R_k_t0 = track.R.back().transpose();
  ForceIntegral f;
  Eigen::Vector3d P = Eigen::Vector3d::Zero(), a_prev = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < track.times.size(); ++i) {
    const Eigen::Vector3d a = R_k_t0 * track.R[i] * track.imu[i].specific_force;
    if (i > 0) {
      const double h = utimeToSeconds(track.times[i] - track.times[i - 1]);
      const Eigen::Vector3d V_new = f.V + 0.5 * h * (a_prev + a);
      P += 0.5 * h * (f.V + V_new);
      f.V = V_new;
    }
    a_prev = a;
    if (f.P_at_pose.size() < w.poses.size() && track.times[i] == w.poses[f.P_at_pose.size()].utime)
      f.P_at_pose.push_back(P);
  }
  if (f.P_at_pose.size() != w.poses.size()) return std::nullopt;
  return f;
}

/// Stage 2: the window's statistics (into `m`), and whether it was static.
struct Extractor::WindowStats {
  Eigen::Vector3d mean_f = Eigen::Vector3d::Zero();  ///< [m/s^2] mean specific force
  Eigen::Vector3d mean_w = Eigen::Vector3d::Zero();  ///< [rad/s] mean angular rate
  double spread2 = 0;                                ///< [m^2/s^4] sum of squared force deviations
};

Extractor::WindowStats Extractor::windowStatistics(const Window& w, Measurement& m) const {
  WindowStats st;
  double rate_sum = 0, rate_spread2 = 0, displacement = 0, turned = 0;
  for (const auto& s : w.imu) {
    rate_sum += s.angular_velocity.norm();
    st.mean_f += s.specific_force;
    st.mean_w += s.angular_velocity;
  }
  if (!w.imu.empty()) {
    st.mean_f /= w.imu.size();
    st.mean_w /= w.imu.size();
  }
  for (const auto& s : w.imu) {
    st.spread2 += (s.specific_force - st.mean_f).squaredNorm();
    rate_spread2 += (s.angular_velocity - st.mean_w).squaredNorm();
  }
  for (const auto& ps : w.poses) {
    displacement = std::max(displacement, ps.p.norm());
    turned = std::max(turned, rotationAngle(ps.R));
  }
  m.mean_angular_rate = w.imu.empty() ? 0 : rate_sum / w.imu.size();
  m.specific_force_spread = w.imu.empty() ? 0 : std::sqrt(st.spread2 / w.imu.size());
  // Static: the odometry has not moved or turned, and neither IMU signal varies beyond its
  // noise (the gyro's mean is its bias, which may exceed the threshold).
  const double rate_spread = w.imu.empty() ? 0 : std::sqrt(rate_spread2 / w.imu.size());
  m.is_static = w.imu.size() > 1 && rate_spread < p_.static_max_rate_radps &&
                displacement < p_.static_max_displacement_m && turned < p_.static_max_rotation_rad &&
                m.specific_force_spread < p_.static_max_force_spread_mps2;
  return st;
}

/// Stage 3 (moving): least squares in x = (p0, v0, g_k): p_k(t_j) - P(t_j) = p0 + v0 dt_j -
/// g_k dt_j^2 / 2. Sets the velocity change the fit removed.
Extractor::GravityFit Extractor::fitMoving(const Window& w, const ForceIntegral& f, Measurement& m) const {
  Eigen::Matrix<double, 9, 9> H = Eigen::Matrix<double, 9, 9>::Zero();
  Eigen::Matrix<double, 9, 1> b = Eigen::Matrix<double, 9, 1>::Zero();
  auto rowsAt = [](double dt) {
    Eigen::Matrix<double, 3, 9> A;
    A << Eigen::Matrix3d::Identity(), dt * Eigen::Matrix3d::Identity(), -0.5 * dt * dt * Eigen::Matrix3d::Identity();
    return A;
  };
  for (size_t j = 0; j < w.poses.size(); ++j) {
    const Eigen::Matrix<double, 3, 9> A = rowsAt(w.poses[j].dt);
    H += A.transpose() * A;
    b += A.transpose() * (w.poses[j].p - f.P_at_pose[j]);
  }
  const Eigen::LDLT<Eigen::Matrix<double, 9, 9>> ldlt(H);
  const Eigen::Matrix<double, 9, 1> x = ldlt.solve(b);
  double rss = 0;
  for (size_t j = 0; j < w.poses.size(); ++j)
    rss += (w.poses[j].p - f.P_at_pose[j] - rowsAt(w.poses[j].dt) * x).squaredNorm();
  const int dof = 3 * static_cast<int>(w.poses.size()) - 9;
  const double var = std::max(dof > 0 ? rss / dof : 0.0, p_.position_sigma_m * p_.position_sigma_m);
  const Eigen::Matrix<double, 9, 9> cov = var * ldlt.solve(Eigen::Matrix<double, 9, 9>::Identity());
  GravityFit fit;
  fit.g_k = x.tail<3>();
  const Eigen::Vector3d u = fit.g_k.normalized();
  const Eigen::Matrix3d Pt = Eigen::Matrix3d::Identity() - u * u.transpose();
  fit.tilt_var = (Pt * cov.bottomRightCorner<3, 3>() * Pt).trace() / 2 / fit.g_k.squaredNorm();
  // v(t1) - v(t0) = V(t1) - g_k T.
  m.velocity_change_rate = (f.V - fit.g_k * m.window_s).norm() / m.window_s;
  return fit;
}

/// Stage 4: g_k checked, and the measurement's sigma: the fit's tilt variance, the consistency
/// of |g_k| with g, the gyro bias's uncertainty over the window, the floor.
bool Extractor::finishMeasurement(const Pending& kf, const GravityFit& fit, Measurement& m, std::string* why) const {
  const double g = p_.gravity_mps2;
  if (!fit.g_k.allFinite() || fit.g_k.norm() < 0.5 * g) {
    *why = "no gravity in the window (|g_k| = " + fmt(fit.g_k.norm()) + " m/s^2)";
    return false;
  }
  m.up_body = fit.g_k.normalized();
  m.gravity_norm_error = std::abs(fit.g_k.norm() - g);
  if (m.gravity_norm_error > p_.max_norm_error_mps2) {
    *why = "|g_k| off by " + fmt(m.gravity_norm_error) + " m/s^2";
    return false;
  }
  // The length error of g_k measures what the fit did not model; the same is expected across.
  const double consistency = m.gravity_norm_error / g;
  // A gyro bias error d tilts R_kb(t) by d (t1 - t) on average d T / 2 over the window.
  const double bias_tilt = std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(P_bias_).eigenvalues().maxCoeff()) * m.window_s / 2;
  m.sigma_rad = std::sqrt(fit.tilt_var + consistency * consistency + bias_tilt * bias_tilt +
                          p_.sigma_floor_rad * p_.sigma_floor_rad);
  if (!(m.sigma_rad <= p_.sigma_ceiling_rad)) {
    *why = "sigma " + fmt(m.sigma_rad) + " rad above the ceiling";
    return false;
  }
  m.window_sigma_rad = m.sigma_rad;
  const double spacing = last_keyframe_utime_ < 0 ? m.window_s : utimeToSeconds(kf.utime - last_keyframe_utime_);
  if (p_.decorrelate_overlap && spacing > 0 && spacing < m.window_s) m.sigma_rad *= std::sqrt(m.window_s / spacing);
  return true;
}

std::optional<Measurement> Extractor::measure(const Pending& kf, std::string* why) {
  Window w;
  if (!gatherWindow(kf, w, why)) return std::nullopt;
  Measurement m;
  m.keyframe_id = kf.id;
  m.utime = kf.utime;
  m.window_s = utimeToSeconds(w.t1 - w.t0);
  m.num_samples = static_cast<int>(w.imu.size());
  const auto force = integrateForce(w);
  if (!force) {
    *why = "odometry poses and IMU do not line up";
    return std::nullopt;
  }
  const WindowStats st = windowStatistics(w, m);
  GravityFit fit;
  if (m.is_static) {
    // At rest the specific force is g u: its mean over the window (no rotation to undo; the
    // gyro's, with a bias not yet known, would only add its drift) ...
    const double g = p_.gravity_mps2;
    fit.g_k = st.mean_f;
    fit.tilt_var = (p_.accel_noise * p_.accel_noise / m.window_s + st.spread2 / w.imu.size() / w.imu.size()) / (g * g);
    // ... and the gyro reads its bias.
    updateBias(st.mean_w - gyro_bias_, Eigen::Matrix3d::Identity(), p_.gyro_noise * p_.gyro_noise / m.window_s);
    bias_utime_ = w.t1;
  } else {
    fit = fitMoving(w, *force, m);
  }
  if (!finishMeasurement(kf, fit, m, why)) return std::nullopt;
  return m;
}

// Format of Extractor::save (the gravity node's checkpoint): the gyro bias (3 float64), its
// covariance (9), int64 the bias's last update, int64 the last keyframe measured; the queued
// keyframes (count + int64 id, int64 time); the odometry poses (count + int64 time, 12 float64);
// the IMU buffer (count + samples, common/state_io.hpp; 0 when saved without it).
void Extractor::save(ByteWriter& w, ImuBuffer imu) const {
  state::put(w, gyro_bias_);
  state::put(w, P_bias_);
  w.put(bias_utime_), w.put(last_keyframe_utime_);
  state::putAll(w, pending_, [](ByteWriter& o, const Pending& k) { o.put(k.id), o.put(k.utime); });
  state::putAll(w, odometry_, [](ByteWriter& o, const OdometryPose& q) { o.put(q.utime), state::put(o, q.T_odom_body); });
  if (imu == ImuBuffer::Keep) state::putAll(w, imu_, [](ByteWriter& o, const ImuSample& x) { state::put(o, x); });
  else w.put(uint64_t{0});
}

void Extractor::restore(ByteReader& r) {
  gyro_bias_ = state::get<Eigen::Vector3d>(r, "the gyro bias");
  P_bias_ = state::get<Eigen::Matrix3d>(r, "the gyro bias covariance");
  bias_utime_ = r.get<int64_t>("the bias's time");
  last_keyframe_utime_ = r.get<int64_t>("the last keyframe's time");
  state::getAll(r, 16, "the queued keyframes", pending_, [](ByteReader& i) {
    Pending k{};
    k.id = i.get<int64_t>("a keyframe id");
    k.utime = i.get<int64_t>("a keyframe time");
    return k;
  });
  state::getAll(r, 8 + 96, "the odometry poses", odometry_, [](ByteReader& i) {
    OdometryPose q;
    q.utime = i.get<int64_t>("an odometry time");
    q.T_odom_body = state::getIsometry(i, "an odometry pose");
    return q;
  });
  state::getAll(r, 8 + 8 + 48 + 1, "the IMU buffer", imu_, [](ByteReader& i) { return state::getImu(i); });
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the gravity state");
}

}  // namespace gcslam::gravity
