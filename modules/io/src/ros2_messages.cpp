#include "gcslam/io/ros2_messages.hpp"

#include <algorithm>
#include <cmath>

#include "gcslam/common/time.hpp"
#include "gcslam/io/cdr.hpp"

namespace gcslam::io::ros2 {
namespace {

struct Header {
  int64_t utime = 0;
  std::string frame_id;
};

// std_msgs/msg/Header: builtin_interfaces/msg/Time stamp (int32 sec, uint32 nanosec), string
// frame_id.
Header readHeader(cdr::Reader& r) {
  Header h;
  const int32_t sec = r.get<int32_t>("header.stamp.sec");
  const uint32_t nsec = r.get<uint32_t>("header.stamp.nanosec");
  if (nsec >= 1'000'000'000u) r.fail("header.stamp.nanosec " + std::to_string(nsec) + " is not below 1e9");
  h.utime = int64_t{sec} * 1'000'000 + nsec / 1000;
  h.frame_id = r.getString("header.frame_id");
  return h;
}

Eigen::Vector3d readVector3(cdr::Reader& r, const char* what) {
  double v[3];
  r.getArray(v, 3, what);
  return {v[0], v[1], v[2]};
}

cdr::Reader reader(std::string_view cdr) { return cdr::Reader(cdr.data(), cdr.size()); }

}  // namespace

// sensor_msgs/msg/PointCloud2: Header header, uint32 height, uint32 width, PointField[] fields
// (string name, uint32 offset, uint8 datatype, uint32 count), bool is_bigendian, uint32
// point_step, uint32 row_step, uint8[] data, bool is_dense.
LidarScan decodePointCloud2(std::string_view cdr, const Eigen::Isometry3d& T_body_lidar, CloudCounts* counts) {
  cdr::Reader r = reader(cdr);
  const Header h = readHeader(r);
  CloudView v;
  v.stamp_utime = h.utime;
  v.frame_id = h.frame_id;
  v.height = r.get<uint32_t>("height");
  v.width = r.get<uint32_t>("width");
  // A field is at least 4 (name length) + 4 + 1 + 4 bytes.
  const uint32_t n = r.getCount(13, "fields");
  v.fields.resize(n);
  for (auto& f : v.fields) {
    f.name = r.getString("fields[].name");
    f.offset = r.get<uint32_t>("fields[].offset");
    f.datatype = r.get<uint8_t>("fields[].datatype");
    f.count = r.get<uint32_t>("fields[].count");
  }
  v.big_endian = r.getBool("is_bigendian");
  v.point_step = r.get<uint32_t>("point_step");
  r.get<uint32_t>("row_step");
  const std::string_view data = r.getByteSequence("data");
  v.data = reinterpret_cast<const uint8_t*>(data.data());
  v.size = data.size();
  return scanFromCloud(v, T_body_lidar, counts);
}

// livox_ros_driver2/msg/CustomMsg: Header header, uint64 timebase [ns], uint32 point_num, uint8
// lidar_id, uint8[3] rsvd, CustomPoint[] points; CustomPoint: uint32 offset_time [ns after
// timebase], float32 x, y, z, uint8 reflectivity, uint8 tag, uint8 line.
LidarScan decodeLivoxCustomMsg(std::string_view cdr, const Eigen::Isometry3d& T_body_lidar, CloudCounts* counts) {
  cdr::Reader r = reader(cdr);
  const Header h = readHeader(r);
  const uint64_t timebase = r.get<uint64_t>("timebase");
  r.get<uint32_t>("point_num");
  r.get<uint8_t>("lidar_id");
  uint8_t rsvd[3];
  r.getArray(rsvd, 3, "rsvd");
  const uint32_t n = r.getCount(19, "points");  // 4 + 12 + 3 bytes, the first aligned
  struct Point {
    uint32_t dt;
    float x, y, z;
    uint8_t reflectivity, line;
  };
  std::vector<Point> pts;  // the usable ones
  pts.reserve(n);
  uint32_t t0 = UINT32_MAX, t1 = 0;
  for (uint32_t i = 0; i < n; ++i) {
    Point p;
    p.dt = r.get<uint32_t>("points[].offset_time");
    p.x = r.get<float>("points[].x"), p.y = r.get<float>("points[].y"), p.z = r.get<float>("points[].z");
    p.reflectivity = r.get<uint8_t>("points[].reflectivity");
    r.get<uint8_t>("points[].tag");
    p.line = r.get<uint8_t>("points[].line");
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || std::abs(p.x) > 1e6 || std::abs(p.y) > 1e6 ||
        std::abs(p.z) > 1e6 || (p.x == 0 && p.y == 0 && p.z == 0)) {
      ++counts->dropped_points;
      continue;
    }
    t0 = std::min(t0, p.dt), t1 = std::max(t1, p.dt);
    pts.push_back(p);
  }
  if (pts.empty()) t0 = t1 = 0;
  // The time base is absolute [ns]; a driver without a synchronised clock gives one near zero,
  // and then the header stamp is the time.
  // Accepted between 2001 and 2096.
  const int64_t base_ns = timebase > 1'000'000'000'000'000'000ull && timebase < 4'000'000'000'000'000'000ull
                              ? static_cast<int64_t>(timebase)
                              : h.utime * 1000;
  LidarScan s;
  s.frame_id = h.frame_id.empty() ? "livox" : h.frame_id;
  s.T_body_lidar = T_body_lidar;
  s.utime = (base_ns + t0) / 1000;
  int max_line = -1;
  s.points.reserve(pts.size());
  for (const Point& p : pts) {
    LidarPoint q;
    q.x = p.x, q.y = p.y, q.z = p.z;
    q.intensity = p.reflectivity;
    q.ring = p.line;
    q.t = static_cast<float>(static_cast<double>(base_ns + p.dt - s.utime * 1000) * 1e-9);
    max_line = std::max<int>(max_line, p.line);
    s.points.push_back(q);
  }
  s.sweep_duration = static_cast<float>((t1 - t0) * 1e-9);
  s.num_rings = max_line + 1;
  counts->had_time = true;
  return s;
}

// sensor_msgs/msg/Imu: Header header, geometry_msgs/Quaternion orientation (float64 x y z w),
// float64[9] orientation_covariance, Vector3 angular_velocity, float64[9] its covariance,
// Vector3 linear_acceleration, float64[9] its covariance.
ImuSample decodeImu(std::string_view cdr) {
  cdr::Reader r = reader(cdr);
  const Header h = readHeader(r);
  double q[4], cov[9];
  r.getArray(q, 4, "orientation");
  r.getArray(cov, 9, "orientation_covariance");
  ImuSample s;
  s.utime = h.utime;
  s.frame_id = h.frame_id.empty() ? "body" : h.frame_id;
  s.angular_velocity = readVector3(r, "angular_velocity");
  double skip[9];
  r.getArray(skip, 9, "angular_velocity_covariance");
  s.specific_force = readVector3(r, "linear_acceleration");
  r.getArray(skip, 9, "linear_acceleration_covariance");
  s.q_world_body = imuOrientation(q[3], q[0], q[1], q[2], cov[0]);
  return s;
}

// sensor_msgs/msg/NavSatFix: Header header, NavSatStatus status (int8 status, uint16 service),
// float64 latitude, longitude, altitude, float64[9] position_covariance (ENU), uint8
// position_covariance_type.
GpsFix decodeNavSatFix(std::string_view cdr) {
  cdr::Reader r = reader(cdr);
  const Header h = readHeader(r);
  const int8_t status = r.get<int8_t>("status.status");
  r.get<uint16_t>("status.service");
  GpsFix f;
  f.utime = h.utime;
  f.frame_id = h.frame_id.empty() ? "gps" : h.frame_id;
  f.latitude_deg = r.get<double>("latitude");
  f.longitude_deg = r.get<double>("longitude");
  f.altitude_m = r.get<double>("altitude");
  double cov[9];
  r.getArray(cov, 9, "position_covariance");
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) f.cov_enu(i, j) = cov[3 * i + j];
  r.get<uint8_t>("position_covariance_type");
  f.fix_type = navSatFixType(status, f.cov_enu);
  return f;
}

// nav_msgs/msg/Odometry: Header header, string child_frame_id, PoseWithCovariance pose (Pose:
// Point position, Quaternion orientation; float64[36]), TwistWithCovariance twist (Twist:
// Vector3 linear, Vector3 angular; float64[36]).
WheelOdom decodeOdometry(std::string_view cdr) {
  cdr::Reader r = reader(cdr);
  const Header h = readHeader(r);
  const std::string child = r.getString("child_frame_id");
  double pose[7], cov[36];
  r.getArray(pose, 7, "pose.pose");
  r.getArray(cov, 36, "pose.covariance");
  WheelOdom w;
  w.utime = h.utime;
  w.frame_id = child.empty() ? "body" : child;
  w.linear_velocity = readVector3(r, "twist.twist.linear");
  w.angular_velocity = readVector3(r, "twist.twist.angular");
  r.getArray(cov, 36, "twist.covariance");
  for (int i = 0; i < 6; ++i) {
    const double v = cov[7 * i];  // the diagonal
    if (v > 0 && std::isfinite(v)) w.velocity_variance[i] = v;
  }
  return w;
}

// std_msgs/msg/String: string data.
std::string decodeString(std::string_view cdr) {
  cdr::Reader r = reader(cdr);
  return r.getString("data");
}

}  // namespace gcslam::io::ros2
