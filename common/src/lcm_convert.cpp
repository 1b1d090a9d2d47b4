#include "gcslam/common/lcm_convert.hpp"

#include <stdexcept>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/validate.hpp"

namespace gcslam {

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

LidarScan fromLcm(const gcslam::lidar_scan_t& m) {
  const size_t n = static_cast<size_t>(m.num_points);
  if (m.num_points < 0 || m.x.size() != n || m.y.size() != n || m.z.size() != n ||
      m.intensity.size() != n || m.ring.size() != n || m.t_offset.size() != n)
    throw std::invalid_argument("lidar_scan_t: array sizes disagree with num_points");
  LidarScan s;
  s.utime = m.utime;
  s.frame_id = m.frame_id;
  s.sweep_duration = m.sweep_duration;
  s.num_rings = m.num_rings;
  s.T_body_lidar = fromPositionQwxyz(m.body_position_lidar, m.body_q_wxyz_lidar);
  s.points.resize(n);
  for (size_t i = 0; i < n; ++i)
    s.points[i] = LidarPoint{m.x[i], m.y[i], m.z[i], m.intensity[i], m.ring[i], m.t_offset[i]};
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
  const Eigen::Quaterniond q = s.q_world_body.value_or(Eigen::Quaterniond::Identity());
  toQwxyz(q, m.q_wxyz_world_body);
  return m;
}

ImuSample fromLcm(const gcslam::imu_t& m) {
  ImuSample s;
  s.utime = m.utime;
  s.frame_id = m.frame_id;
  s.angular_velocity = Eigen::Vector3d(m.angular_velocity);
  s.specific_force = Eigen::Vector3d(m.specific_force);
  if (m.has_orientation)
    s.q_world_body = Eigen::Quaterniond(m.q_wxyz_world_body[0], m.q_wxyz_world_body[1],
                                        m.q_wxyz_world_body[2], m.q_wxyz_world_body[3]);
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

WheelOdom fromLcm(const gcslam::wheel_odom_t& m) {
  WheelOdom w;
  w.utime = m.utime;
  w.frame_id = m.frame_id;
  w.linear_velocity = Eigen::Vector3d(m.linear_velocity);
  w.angular_velocity = Eigen::Vector3d(m.angular_velocity);
  for (int i = 0; i < 6; ++i) w.velocity_variance[i] = m.velocity_variance[i];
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

GpsFix fromLcm(const gcslam::gps_fix_t& m) {
  if (m.fix_type < gcslam::gps_fix_t::FIX_NONE || m.fix_type > gcslam::gps_fix_t::FIX_FIXED)
    throw std::invalid_argument("gps_fix_t: fix_type " + std::to_string(m.fix_type) +
                                " out of range");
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

StampedPose fromLcm(const gcslam::odometry_t& m) {
  return StampedPose{m.utime, fromPositionQwxyz(m.position, m.q_wxyz)};
}

StampedPose fromLcm(const gcslam::pose_t& m) {
  return StampedPose{m.utime, fromPositionQwxyz(m.position, m.q_wxyz)};
}

std::vector<std::pair<int64_t, Eigen::Isometry3d>> keyframePoses(const gcslam::path_t& m) {
  std::vector<std::pair<int64_t, Eigen::Isometry3d>> poses;
  poses.reserve(static_cast<size_t>(m.num_poses));
  for (int i = 0; i < m.num_poses; ++i) {
    const Eigen::Isometry3d T = fromPositionQwxyz(m.position[i].data(), m.q_wxyz[i].data());
    if (!isFinite(T))
      throw std::invalid_argument("path at " + std::to_string(m.utime) + ": non-finite pose of keyframe " +
                                  std::to_string(m.ids[i]));
    poses.emplace_back(m.ids[i], T);
  }
  return poses;
}

}  // namespace gcslam
