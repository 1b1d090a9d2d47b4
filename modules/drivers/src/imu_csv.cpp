#include "gcslam/drivers/imu_csv.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace gcslam::drivers {

ImuLine parseImuLine(const std::string& raw, int64_t arrival_utime, const std::string& frame_id) {
  ImuLine out;
  std::string line = raw;
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) line.pop_back();
  size_t first = line.find_first_not_of(" \t");
  if (first == std::string::npos || line[first] == '#') {
    out.comment = true;
    return out;
  }
  std::vector<std::string> f(1);
  for (size_t i = first; i < line.size(); ++i) {
    if (line[i] == ',') f.emplace_back();
    else f.back() += line[i];
  }
  if (f.size() != 7 && f.size() != 11) {
    out.error = std::to_string(f.size()) + " fields, expected 7 (utime_us,gx,gy,gz,ax,ay,az) or 11 (plus qw,qx,qy,qz)";
    return out;
  }
  errno = 0;
  char* end = nullptr;
  const long long utime = std::strtoll(f[0].c_str(), &end, 10);
  if (f[0].empty() || !end || *end || errno == ERANGE || utime < 0) {
    out.error = "field 1 (utime_us) is not a non-negative integer: '" + f[0] + "'";
    return out;
  }
  std::vector<double> v(f.size() - 1);
  for (size_t i = 1; i < f.size(); ++i) {
    end = nullptr;
    errno = 0;
    v[i - 1] = std::strtod(f[i].c_str(), &end);
    if (f[i].empty() || !end || *end || errno == ERANGE || !std::isfinite(v[i - 1])) {
      out.error = "field " + std::to_string(i + 1) + " is not a finite number: '" + f[i] + "'";
      return out;
    }
  }
  ImuSample s;
  s.utime = utime == 0 ? arrival_utime : utime;
  s.frame_id = frame_id;
  s.angular_velocity = Eigen::Vector3d(v[0], v[1], v[2]);
  s.specific_force = Eigen::Vector3d(v[3], v[4], v[5]);
  if (v.size() == 10) {
    const Eigen::Quaterniond q(v[6], v[7], v[8], v[9]);
    if (std::abs(q.norm() - 1.0) > 1e-3) {
      out.error = "the quaternion's norm is " + std::to_string(q.norm()) + ", not 1";
      return out;
    }
    s.q_world_body = q.normalized();
  }
  out.sample = s;
  return out;
}

std::string imuLine(const ImuSample& s) {
  char buf[512];
  int n = std::snprintf(buf, sizeof buf, "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g",
                        static_cast<long long>(s.utime), s.angular_velocity.x(), s.angular_velocity.y(),
                        s.angular_velocity.z(), s.specific_force.x(), s.specific_force.y(), s.specific_force.z());
  if (s.q_world_body)
    std::snprintf(buf + n, sizeof buf - n, ",%.17g,%.17g,%.17g,%.17g", s.q_world_body->w(),
                  s.q_world_body->x(), s.q_world_body->y(), s.q_world_body->z());
  return std::string(buf) + "\n";
}

}  // namespace gcslam::drivers
