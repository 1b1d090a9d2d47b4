#include "gcslam/common/state_io.hpp"

#include <cmath>

namespace gcslam::state {

void put(ByteWriter& w, const Eigen::Isometry3d& T) { put(w, Eigen::Matrix<double, 3, 4>(T.matrix().topRows<3>())); }

Eigen::Isometry3d getIsometry(ByteReader& r, const char* what) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.matrix().topRows<3>() = get<Eigen::Matrix<double, 3, 4>>(r, what);
  if (!T.matrix().allFinite()) r.fail(std::string(what) + " is not finite");
  return T;
}

void put(ByteWriter& w, const std::string& s) {
  w.put(static_cast<uint64_t>(s.size()));
  w.putBytes(s.data(), s.size());
}

std::string getString(ByteReader& r, const char* what) {
  std::string s(static_cast<size_t>(getCount(r, 1, what)), '\0');
  r.getBytes(s.data(), s.size(), what);
  return s;
}

uint64_t getCount(ByteReader& r, size_t item_bytes, const char* what) {
  const auto n = r.get<uint64_t>(what);
  if (item_bytes > 0 && n > r.remaining() / item_bytes)
    r.fail(std::string(what) + ": says " + std::to_string(n) + " items but " + std::to_string(r.remaining()) +
           " bytes follow");
  return n;
}

void put(ByteWriter& w, const std::vector<Eigen::Vector3f>& pts) {
  w.put(static_cast<uint64_t>(pts.size()));
  for (const auto& p : pts) put(w, p);
}

std::vector<Eigen::Vector3f> getPoints(ByteReader& r, const char* what) {
  std::vector<Eigen::Vector3f> pts(static_cast<size_t>(getCount(r, 3 * sizeof(float), what)));
  for (auto& p : pts) p = get<Eigen::Vector3f>(r, what);
  return pts;
}

void put(ByteWriter& w, const ImuSample& s) {
  w.put(s.utime);
  put(w, s.frame_id);
  put(w, s.angular_velocity);
  put(w, s.specific_force);
  w.put(static_cast<uint8_t>(s.q_world_body.has_value()));
  if (s.q_world_body) put(w, s.q_world_body->coeffs());
}

ImuSample getImu(ByteReader& r) {
  ImuSample s;
  s.utime = r.get<int64_t>("an IMU sample's time");
  s.frame_id = getString(r, "an IMU sample's frame");
  s.angular_velocity = get<Eigen::Vector3d>(r, "an IMU sample's rate");
  s.specific_force = get<Eigen::Vector3d>(r, "an IMU sample's force");
  if (r.get<uint8_t>("an IMU sample's attitude flag")) {
    Eigen::Quaterniond q;
    q.coeffs() = get<Eigen::Vector4d>(r, "an IMU sample's attitude");
    s.q_world_body = q;
  }
  return s;
}

void put(ByteWriter& w, const WheelOdom& s) {
  w.put(s.utime);
  put(w, s.frame_id);
  put(w, s.linear_velocity);
  put(w, s.angular_velocity);
  put(w, s.velocity_variance);
}

WheelOdom getWheel(ByteReader& r) {
  WheelOdom s;
  s.utime = r.get<int64_t>("a wheel sample's time");
  s.frame_id = getString(r, "a wheel sample's frame");
  s.linear_velocity = get<Eigen::Vector3d>(r, "a wheel sample's velocity");
  s.angular_velocity = get<Eigen::Vector3d>(r, "a wheel sample's rate");
  s.velocity_variance = get<Eigen::Matrix<double, 6, 1>>(r, "a wheel sample's variance");
  return s;
}

void put(ByteWriter& w, const LidarScan& s) {
  w.put(s.utime);
  put(w, s.frame_id);
  w.put(s.sweep_duration);
  w.put(static_cast<int32_t>(s.num_rings));
  put(w, s.T_body_lidar);
  w.put(static_cast<uint64_t>(s.points.size()));
  for (const auto& p : s.points) {
    w.put(p.x), w.put(p.y), w.put(p.z), w.put(p.intensity), w.put(p.ring), w.put(p.t);
  }
}

LidarScan getScan(ByteReader& r) {
  LidarScan s;
  s.utime = r.get<int64_t>("a scan's time");
  s.frame_id = getString(r, "a scan's frame");
  s.sweep_duration = r.get<float>("a scan's sweep");
  s.num_rings = r.get<int32_t>("a scan's rings");
  s.T_body_lidar = getIsometry(r, "a scan's extrinsic");
  constexpr size_t kPointBytes = 5 * sizeof(float) + sizeof(int16_t);
  s.points.resize(static_cast<size_t>(getCount(r, kPointBytes, "a scan's points")));
  for (auto& p : s.points) {
    p.x = r.get<float>("a point"), p.y = r.get<float>("a point"), p.z = r.get<float>("a point");
    p.intensity = r.get<float>("a point"), p.ring = r.get<int16_t>("a point"), p.t = r.get<float>("a point");
  }
  return s;
}

}  // namespace gcslam::state
