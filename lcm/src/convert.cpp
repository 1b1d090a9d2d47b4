#include "gcslam/lcm/convert.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/validate.hpp"

namespace gcslam::lcm {

namespace {

/// Throws InvalidMessage "<what>: <problem>" unless `problem` is empty.
void refuseIf(const std::string& problem, const std::string& what) {
  if (!problem.empty()) throw InvalidMessage(what + ": " + problem);
}

std::string at(const char* kind, int64_t utime) { return std::string(kind) + " at " + std::to_string(utime); }

void toRowMajor(const Matrix6d& M, double out[36]) {
  for (int i = 0; i < 36; ++i) out[i] = M(i / 6, i % 6);
}

Matrix6d fromRowMajor(const double m[36]) {
  Matrix6d M;
  for (int i = 0; i < 36; ++i) M(i / 6, i % 6) = m[i];
  return M;
}

/// The message's pose; InvalidMessage "<what>: non-finite pose" if it is not one.
Eigen::Isometry3d finitePose(const double position[3], const double q_wxyz[4], const std::string& what) {
  const Eigen::Isometry3d T = fromPositionQwxyz(position, q_wxyz);
  if (!isFinite(T)) throw InvalidMessage(what + ": non-finite pose");
  return T;
}

}  // namespace

// --- sensor inputs ------------------------------------------------------------------------

gcslam::lidar_scan_t toLcm(const LidarScan& s) {
  gcslam::lidar_scan_t m;
  m.utime = s.utime;
  m.frame_id = s.frame_id;
  m.sweep_duration = s.sweep_duration;
  m.num_rings = static_cast<int16_t>(s.num_rings);
  toPositionQwxyz(s.T_body_lidar, m.body_position_lidar, m.body_q_wxyz_lidar);
  const size_t n = s.points.size();
  m.num_points = static_cast<int32_t>(n);
  m.x.resize(n);
  m.y.resize(n);
  m.z.resize(n);
  m.intensity.resize(n);
  m.ring.resize(n);
  m.t_offset.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& p = s.points[i];
    m.x[i] = p.x;
    m.y[i] = p.y;
    m.z[i] = p.z;
    m.intensity[i] = p.intensity;
    m.ring[i] = p.ring;
    m.t_offset[i] = p.t;
  }
  return m;
}

LidarScan fromLcmUnchecked(const gcslam::lidar_scan_t& m, size_t max_points) {
  const size_t n = static_cast<size_t>(m.num_points);
  if (m.num_points < 0 || m.x.size() != n || m.y.size() != n || m.z.size() != n || m.intensity.size() != n ||
      m.ring.size() != n || m.t_offset.size() != n)
    throw InvalidMessage(at("scan", m.utime) + ": array sizes disagree with num_points");
  LidarScan s;
  s.utime = m.utime;
  s.frame_id = m.frame_id;
  s.sweep_duration = m.sweep_duration;
  s.num_rings = m.num_rings;
  s.T_body_lidar = fromPositionQwxyz(m.body_position_lidar, m.body_q_wxyz_lidar);
  const size_t stride = max_points > 0 ? std::max<size_t>(1, (n + max_points - 1) / max_points) : 1;
  s.points.reserve(n / stride + 1);
  for (size_t i = 0; i < n; i += stride)
    s.points.push_back(LidarPoint{m.x[i], m.y[i], m.z[i], m.intensity[i], m.ring[i], m.t_offset[i]});
  return s;
}

LidarScan fromLcm(const gcslam::lidar_scan_t& m, size_t max_points) {
  LidarScan s = fromLcmUnchecked(m, max_points);
  refuseIf(checkScanHeader(s), at("scan", s.utime));
  removeNonFinitePoints(s);
  return s;
}

gcslam::imu_t toLcm(const ImuSample& s) {
  gcslam::imu_t m;
  m.utime = s.utime;
  m.frame_id = s.frame_id;
  for (int i = 0; i < 3; ++i) {
    m.angular_velocity[i] = s.angular_velocity[i];
    m.specific_force[i] = s.specific_force[i];
  }
  m.has_orientation = s.q_world_body.has_value();
  toQwxyz(s.q_world_body.value_or(Eigen::Quaterniond::Identity()), m.q_wxyz_world_body);
  return m;
}

ImuSample fromLcmUnchecked(const gcslam::imu_t& m) {
  ImuSample s;
  s.utime = m.utime;
  s.frame_id = m.frame_id;
  s.angular_velocity = Eigen::Vector3d(m.angular_velocity);
  s.specific_force = Eigen::Vector3d(m.specific_force);
  if (m.has_orientation)
    s.q_world_body = Eigen::Quaterniond(m.q_wxyz_world_body[0], m.q_wxyz_world_body[1], m.q_wxyz_world_body[2],
                                        m.q_wxyz_world_body[3]);
  return s;
}

ImuSample fromLcm(const gcslam::imu_t& m) {
  ImuSample s = fromLcmUnchecked(m);
  refuseIf(checkImu(s), at("IMU", s.utime));
  return s;
}

gcslam::wheel_odom_t toLcm(const WheelOdom& w) {
  gcslam::wheel_odom_t m;
  m.utime = w.utime;
  m.frame_id = w.frame_id;
  for (int i = 0; i < 3; ++i) {
    m.linear_velocity[i] = w.linear_velocity[i];
    m.angular_velocity[i] = w.angular_velocity[i];
  }
  for (int i = 0; i < 6; ++i) m.velocity_variance[i] = w.velocity_variance[i];
  return m;
}

WheelOdom fromLcmUnchecked(const gcslam::wheel_odom_t& m) {
  WheelOdom w;
  w.utime = m.utime;
  w.frame_id = m.frame_id;
  w.linear_velocity = Eigen::Vector3d(m.linear_velocity);
  w.angular_velocity = Eigen::Vector3d(m.angular_velocity);
  for (int i = 0; i < 6; ++i) w.velocity_variance[i] = m.velocity_variance[i];
  return w;
}

WheelOdom fromLcm(const gcslam::wheel_odom_t& m) {
  WheelOdom w = fromLcmUnchecked(m);
  refuseIf(checkWheel(w), at("wheel", w.utime));
  return w;
}

gcslam::gps_fix_t toLcm(const GpsFix& f) {
  gcslam::gps_fix_t m;
  m.utime = f.utime;
  m.frame_id = f.frame_id;
  m.fix_type = static_cast<int8_t>(f.fix_type);
  m.num_satellites = static_cast<int16_t>(f.num_satellites);
  m.latitude_deg = f.latitude_deg;
  m.longitude_deg = f.longitude_deg;
  m.altitude_m = f.altitude_m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.cov_enu[3 * r + c] = f.cov_enu(r, c);
  m.has_heading = f.heading_enu_rad.has_value();
  m.heading_enu_rad = f.heading_enu_rad.value_or(0.0);
  m.heading_sigma_rad = f.heading_sigma_rad;
  return m;
}

GpsFix fromLcmUnchecked(const gcslam::gps_fix_t& m) {
  if (m.fix_type < gcslam::gps_fix_t::FIX_NONE || m.fix_type > gcslam::gps_fix_t::FIX_FIXED)
    throw InvalidMessage(at("GPS", m.utime) + ": fix_type " + std::to_string(m.fix_type) + " out of range");
  GpsFix f;
  f.utime = m.utime;
  f.frame_id = m.frame_id;
  f.fix_type = static_cast<FixType>(m.fix_type);
  f.num_satellites = m.num_satellites;
  f.latitude_deg = m.latitude_deg;
  f.longitude_deg = m.longitude_deg;
  f.altitude_m = m.altitude_m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) f.cov_enu(r, c) = m.cov_enu[3 * r + c];
  if (m.has_heading) f.heading_enu_rad = m.heading_enu_rad;
  f.heading_sigma_rad = m.heading_sigma_rad;
  return f;
}

GpsFix fromLcm(const gcslam::gps_fix_t& m) {
  GpsFix f = fromLcmUnchecked(m);
  refuseIf(checkGps(f), at("GPS", f.utime));
  return f;
}

// --- what the modules publish -------------------------------------------------------------

gcslam::odometry_t toLcm(const OdometryEstimate& e) {
  gcslam::odometry_t m{};
  m.utime = e.utime;
  m.frame_id = "odom";
  m.child_frame_id = "body";
  toPositionQwxyz(e.T_odom_body, m.position, m.q_wxyz);
  for (int i = 0; i < 3; ++i) {
    m.linear_velocity[i] = e.v_body[i];
    m.angular_velocity[i] = e.w_body[i];
  }
  toRowMajor(e.covariance, m.covariance);
  m.health = static_cast<int8_t>(e.health);
  return m;
}

OdometryEstimate fromLcm(const gcslam::odometry_t& m) {
  const std::string what = at("odometry", m.utime);
  if (m.health < gcslam::odometry_t::HEALTH_OK || m.health > gcslam::odometry_t::HEALTH_INITIALISING)
    throw InvalidMessage(what + ": health " + std::to_string(m.health) + " out of range");
  OdometryEstimate e;
  e.utime = m.utime;
  e.T_odom_body = finitePose(m.position, m.q_wxyz, what);
  e.v_body = Eigen::Vector3d(m.linear_velocity);
  e.w_body = Eigen::Vector3d(m.angular_velocity);
  e.covariance = fromRowMajor(m.covariance);
  e.health = static_cast<OdometryHealth>(m.health);
  return e;
}

gcslam::keyframe_t toLcm(const Keyframe& k) {
  gcslam::keyframe_t m{};
  m.id = k.id;
  m.utime = k.utime;
  toPositionQwxyz(k.T_odom_body, m.position, m.q_wxyz);
  toRowMajor(k.rel_covariance, m.rel_covariance);
  const size_t n = k.cloud.size();
  m.num_points = static_cast<int32_t>(n);
  m.x.resize(n);
  m.y.resize(n);
  m.z.resize(n);
  m.intensity.assign(n, 0.0f);
  for (size_t i = 0; i < n; ++i) {
    m.x[i] = k.cloud[i].x();
    m.y[i] = k.cloud[i].y();
    m.z[i] = k.cloud[i].z();
  }
  if (k.intensity.size() == n) std::copy(k.intensity.begin(), k.intensity.end(), m.intensity.begin());
  return m;
}

Keyframe fromLcm(const gcslam::keyframe_t& m, KeyframeCloud cloud) {
  const std::string what = "keyframe " + std::to_string(m.id);
  const size_t n = static_cast<size_t>(std::max(0, m.num_points));
  if (m.x.size() != n || m.y.size() != n || m.z.size() != n || m.intensity.size() != n)
    throw InvalidMessage(what + ": array sizes disagree with num_points");
  Keyframe k;
  k.id = m.id;
  k.utime = m.utime;
  k.T_odom_body = finitePose(m.position, m.q_wxyz, what);
  k.rel_covariance = fromRowMajor(m.rel_covariance);
  if (cloud == KeyframeCloud::Skip) return k;
  k.cloud.reserve(n);
  k.intensity.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(m.x[i]) || !std::isfinite(m.y[i]) || !std::isfinite(m.z[i])) continue;
    k.cloud.emplace_back(m.x[i], m.y[i], m.z[i]);
    k.intensity.push_back(std::isfinite(m.intensity[i]) ? m.intensity[i] : 0.0f);
  }
  return k;
}

gcslam::gravity_t toLcm(const GravityMeasurement& g) {
  gcslam::gravity_t m{};
  m.utime = g.utime;
  m.keyframe_id = g.keyframe_id;
  for (int i = 0; i < 3; ++i) m.up_body[i] = g.up_body[i];
  m.sigma_rad = g.sigma_rad;
  m.weight = 1.0 / (g.sigma_rad * g.sigma_rad);
  m.num_samples = g.num_samples;
  m.window_duration = g.window_s;
  m.gravity_norm_error = g.gravity_norm_error;
  m.specific_force_spread = g.specific_force_spread;
  m.mean_angular_rate = g.mean_angular_rate;
  m.velocity_change_rate = g.velocity_change_rate;
  m.is_static = g.is_static;
  return m;
}

GravityMeasurement fromLcm(const gcslam::gravity_t& m) {
  GravityMeasurement g;
  g.keyframe_id = m.keyframe_id;
  g.utime = m.utime;
  g.up_body = Eigen::Vector3d(m.up_body);
  g.sigma_rad = m.sigma_rad;
  if (!g.up_body.allFinite() || std::abs(g.up_body.norm() - 1) > 1e-3 || !(g.sigma_rad > 0) ||
      !std::isfinite(g.sigma_rad))
    throw InvalidMessage("gravity of keyframe " + std::to_string(m.keyframe_id) +
                         ": not a unit up with a positive sigma");
  g.num_samples = m.num_samples;
  g.window_s = m.window_duration;
  g.gravity_norm_error = m.gravity_norm_error;
  g.specific_force_spread = m.specific_force_spread;
  g.mean_angular_rate = m.mean_angular_rate;
  g.velocity_change_rate = m.velocity_change_rate;
  g.is_static = m.is_static;
  return g;
}

gcslam::loop_t toLcm(const LoopClosure& l) {
  gcslam::loop_t m{};
  m.utime = l.utime;
  m.from_id = l.from_id;
  m.to_id = l.to_id;
  toPositionQwxyz(l.T_from_to, m.position, m.q_wxyz);
  toRowMajor(l.covariance, m.covariance);
  m.descriptor_distance = l.descriptor_distance;
  m.icp_fitness = l.fitness_m2;
  return m;
}

LoopClosure fromLcm(const gcslam::loop_t& m) {
  LoopClosure l;
  l.utime = m.utime;
  l.from_id = m.from_id;
  l.to_id = m.to_id;
  l.T_from_to = fromPositionQwxyz(m.position, m.q_wxyz);
  l.covariance = fromRowMajor(m.covariance);
  if (!isFinite(l.T_from_to) || !l.covariance.allFinite())
    throw InvalidMessage("loop " + std::to_string(m.from_id) + " -> " + std::to_string(m.to_id) + ": non-finite");
  l.descriptor_distance = m.descriptor_distance;
  l.fitness_m2 = m.icp_fitness;
  return l;
}

gcslam::map_match_t toLcm(const MapMatch& mm) {
  gcslam::map_match_t m{};
  m.utime = mm.utime;
  m.keyframe_id = mm.keyframe_id;
  m.map_keyframe_id = mm.map_keyframe_id;
  toPositionQwxyz(mm.T_map_prior, m.map_position, m.map_q_wxyz);
  toPositionQwxyz(mm.T_prior_body, m.position, m.q_wxyz);
  toRowMajor(mm.covariance, m.covariance);
  m.fitness = mm.fitness_m2;
  m.relocalising = mm.relocalising;
  toPositionQwxyz(mm.T_map_session, m.session_position, m.session_q_wxyz);
  return m;
}

MapMatch fromLcm(const gcslam::map_match_t& m) {
  MapMatch mm;
  mm.utime = m.utime;
  mm.keyframe_id = m.keyframe_id;
  mm.map_keyframe_id = m.map_keyframe_id;
  mm.T_map_prior = fromPositionQwxyz(m.map_position, m.map_q_wxyz);
  mm.T_prior_body = fromPositionQwxyz(m.position, m.q_wxyz);
  mm.covariance = fromRowMajor(m.covariance);
  mm.fitness_m2 = m.fitness;
  mm.relocalising = m.relocalising;
  mm.T_map_session = fromPositionQwxyz(m.session_position, m.session_q_wxyz);
  if (!isFinite(mm.T_map_prior) || !isFinite(mm.T_prior_body) || !isFinite(mm.T_map_session) ||
      !mm.covariance.allFinite() || !std::isfinite(mm.fitness_m2))
    throw InvalidMessage("map match of keyframe " + std::to_string(m.keyframe_id) + " onto map keyframe " +
                         std::to_string(m.map_keyframe_id) + ": non-finite");
  return mm;
}

gcslam::path_t toLcm(const KeyframePath& p) {
  gcslam::path_t m{};
  m.utime = p.utime;
  m.frame_id = p.frame_id;
  const size_t n = p.poses.size();
  m.num_poses = static_cast<int32_t>(n);
  m.ids.resize(n);
  m.utimes.resize(n);
  m.position.assign(n, std::vector<double>(3));
  m.q_wxyz.assign(n, std::vector<double>(4));
  for (size_t i = 0; i < n; ++i) {
    m.ids[i] = p.poses[i].id;
    m.utimes[i] = p.poses[i].utime;
    toPositionQwxyz(p.poses[i].T_map_body, m.position[i].data(), m.q_wxyz[i].data());
  }
  return m;
}

KeyframePath fromLcm(const gcslam::path_t& m) {
  const size_t n = static_cast<size_t>(std::max(0, m.num_poses));
  if (m.ids.size() != n || m.utimes.size() != n || m.position.size() != n || m.q_wxyz.size() != n)
    throw InvalidMessage(at("path", m.utime) + ": array sizes disagree with num_poses");
  KeyframePath p;
  p.utime = m.utime;
  p.frame_id = m.frame_id;
  p.poses.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (m.position[i].size() != 3 || m.q_wxyz[i].size() != 4)
      throw InvalidMessage(at("path", m.utime) + ": a pose without 3 + 4 numbers");
    const Eigen::Isometry3d T = fromPositionQwxyz(m.position[i].data(), m.q_wxyz[i].data());
    if (!isFinite(T))
      throw InvalidMessage(at("path", m.utime) + ": non-finite pose of keyframe " + std::to_string(m.ids[i]));
    p.poses.push_back(KeyframePose{m.ids[i], m.utimes[i], T});
  }
  return p;
}

gcslam::pose_t toLcm(const CorrectedPose& p) {
  gcslam::pose_t m{};
  m.utime = p.utime;
  m.frame_id = "map";
  m.child_frame_id = "body";
  toPositionQwxyz(p.T_map_body, m.position, m.q_wxyz);
  toRowMajor(p.covariance, m.covariance);
  return m;
}

CorrectedPose fromLcm(const gcslam::pose_t& m) {
  CorrectedPose p;
  p.utime = m.utime;
  p.T_map_body = finitePose(m.position, m.q_wxyz, at("pose", m.utime));
  p.covariance = fromRowMajor(m.covariance);
  return p;
}

gcslam::octomap_t toLcm(const OctomapBinary& o) {
  gcslam::octomap_t m{};
  m.utime = o.utime;
  m.frame_id = o.frame_id;
  m.resolution = o.resolution_m;
  for (int i = 0; i < 3; ++i) {
    m.min_xyz[i] = o.min_xyz[i];
    m.max_xyz[i] = o.max_xyz[i];
  }
  m.num_bytes = static_cast<int32_t>(o.data.size());
  m.data.assign(o.data.begin(), o.data.end());
  return m;
}

OctomapBinary fromLcm(const gcslam::octomap_t& m) {
  if (!(m.resolution > 0) || !std::isfinite(m.resolution))
    throw InvalidMessage(at("octomap", m.utime) + ": bad resolution " + std::to_string(m.resolution));
  if (m.num_bytes < 0 || m.data.size() != static_cast<size_t>(m.num_bytes))
    throw InvalidMessage(at("octomap", m.utime) + ": data size disagrees with num_bytes");
  OctomapBinary o;
  o.utime = m.utime;
  o.frame_id = m.frame_id;
  o.resolution_m = m.resolution;
  o.min_xyz = Eigen::Vector3d(m.min_xyz);
  o.max_xyz = Eigen::Vector3d(m.max_xyz);
  o.data.assign(m.data.begin(), m.data.end());
  return o;
}

namespace {

ModuleHealth healthOf(int8_t h, const std::string& module) {
  if (h < gcslam::status2_t::HEALTH_OK || h > gcslam::status2_t::HEALTH_ERROR)
    throw InvalidMessage("status of " + module + ": health " + std::to_string(h) + " out of range");
  return static_cast<ModuleHealth>(h);
}

/// The fields status_t and status2_t share.
template <class Msg>
ModuleStatus commonStatus(const Msg& m) {
  ModuleStatus s;
  s.utime = m.utime;
  s.module = m.module;
  s.messages_in = m.messages_in;
  s.messages_out = m.messages_out;
  s.drops = m.drops;
  s.errors = m.errors;
  s.latency_mean_ms = m.latency_mean_ms;
  s.latency_p50_ms = m.latency_p50_ms;
  s.latency_p99_ms = m.latency_p99_ms;
  s.latency_max_ms = m.latency_max_ms;
  s.health = healthOf(m.health, m.module);
  s.message = m.message;
  return s;
}

}  // namespace

gcslam::status2_t toLcm(const ModuleStatus& s) {
  gcslam::status2_t m{};
  m.utime = s.utime;
  m.module = s.module;
  m.messages_in = s.messages_in;
  m.messages_out = s.messages_out;
  m.drops = s.drops;
  m.errors = s.errors;
  m.latency_mean_ms = s.latency_mean_ms;
  m.latency_p50_ms = s.latency_p50_ms;
  m.latency_p99_ms = s.latency_p99_ms;
  m.latency_max_ms = s.latency_max_ms;
  m.health = static_cast<int8_t>(s.health);
  m.message = s.message;
  for (const auto& [name, value] : s.values) {
    m.names.push_back(name);
    m.values.push_back(value);
  }
  m.num_values = static_cast<int32_t>(m.names.size());
  return m;
}

ModuleStatus fromLcm(const gcslam::status2_t& m) {
  ModuleStatus s = commonStatus(m);
  const size_t n = static_cast<size_t>(std::max(0, m.num_values));
  if (m.names.size() != n || m.values.size() != n)
    throw InvalidMessage("status of " + m.module + ": array sizes disagree with num_values");
  for (size_t i = 0; i < n; ++i) s.values.emplace_back(m.names[i], m.values[i]);
  return s;
}

ModuleStatus fromLcm(const gcslam::status_t& m) { return commonStatus(m); }

}  // namespace gcslam::lcm
