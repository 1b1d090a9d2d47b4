#include "gcslam/common/validate.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "gcslam/common/se3.hpp"

namespace gcslam {

std::string checkUtime(int64_t utime) {
  if (utime <= 0) return "timestamp not set (" + std::to_string(utime) + " us)";
  const int64_t now_us = std::chrono::duration_cast<std::chrono::microseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count();
  constexpr int64_t kDayUs = 86'400'000'000;
  if (utime > now_us + kDayUs) return "timestamp more than a day in the future (" + std::to_string(utime) + " us)";
  return {};
}

std::string checkRotation(const Eigen::Matrix3d& R, double tolerance) {
  if (!R.allFinite()) return "non-finite entries";
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  if (orth > tolerance) return "not orthonormal (|R^T R - I| = " + std::to_string(orth) + ")";
  if (R.determinant() < 0) return "a reflection (determinant -1)";
  return {};
}

size_t removeNonFinitePoints(LidarScan& scan) {
  const size_t before = scan.points.size();
  auto bad = [](const LidarPoint& p) {
    return !(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) &&
             std::isfinite(p.intensity) && std::isfinite(p.t));
  };
  scan.points.erase(std::remove_if(scan.points.begin(), scan.points.end(), bad),
                    scan.points.end());
  return before - scan.points.size();
}

std::string checkImu(const ImuSample& s) {
  if (auto t = checkUtime(s.utime); !t.empty()) return t;
  if (!s.angular_velocity.allFinite()) return "non-finite angular velocity";
  if (!s.specific_force.allFinite()) return "non-finite specific force";
  // Beyond any MEMS or tactical IMU range: +-2000 deg/s, +-16 g are common full scales.
  if (s.angular_velocity.cwiseAbs().maxCoeff() > 50.0) return "angular rate above 50 rad/s";
  if (s.specific_force.cwiseAbs().maxCoeff() > 400.0) return "specific force above 400 m/s^2";
  if (s.q_world_body && !s.q_world_body->coeffs().allFinite()) return "non-finite orientation";
  if (s.q_world_body && std::abs(s.q_world_body->norm() - 1.0) > 1e-3)
    return "orientation quaternion not unit";
  return {};
}

std::string checkGps(const GpsFix& f) {
  if (auto t = checkUtime(f.utime); !t.empty()) return t;
  if (!std::isfinite(f.latitude_deg) || !std::isfinite(f.longitude_deg) ||
      !std::isfinite(f.altitude_m))
    return "non-finite position";
  if (std::abs(f.latitude_deg) > 90 || std::abs(f.longitude_deg) > 180)
    return "latitude/longitude out of range";
  if (!f.cov_enu.allFinite()) return "non-finite covariance";
  if (f.cov_enu.diagonal().minCoeff() < 0) return "negative covariance diagonal";
  if (f.heading_enu_rad && !std::isfinite(*f.heading_enu_rad)) return "non-finite heading";
  return {};
}

std::string checkWheel(const WheelOdom& w) {
  if (auto t = checkUtime(w.utime); !t.empty()) return t;
  if (!w.linear_velocity.allFinite() || !w.angular_velocity.allFinite())
    return "non-finite velocity";
  if (!w.velocity_variance.allFinite() || w.velocity_variance.minCoeff() < 0)
    return "invalid velocity variance";
  return {};
}

std::string checkScanHeader(const LidarScan& s) {
  if (auto t = checkUtime(s.utime); !t.empty()) return t;
  if (!std::isfinite(s.sweep_duration) || s.sweep_duration < 0 || s.sweep_duration > 10)
    return "sweep duration out of range";
  if (!isFinite(s.T_body_lidar)) return "non-finite LiDAR extrinsic";
  if (!checkRotation(s.T_body_lidar.linear(), 1e-6).empty())
    return "LiDAR extrinsic rotation not orthonormal";
  return {};
}

TimestampMonitor::Verdict TimestampMonitor::check(int64_t utime) {
  if (!have_last_) {
    have_last_ = true;
    last_ = utime;
    return Verdict::First;
  }
  if (utime == last_) {
    ++duplicates_;
    return Verdict::Duplicate;
  }
  if (utime < last_) {
    ++rewinds_;
    return Verdict::Rewind;
  }
  const bool gap = utime - last_ > max_gap_us_;
  last_ = utime;
  if (gap) {
    ++gaps_;
    return Verdict::Gap;
  }
  return Verdict::Ok;
}

const char* toString(TimestampMonitor::Verdict v) {
  switch (v) {
    case TimestampMonitor::Verdict::Ok: return "ok";
    case TimestampMonitor::Verdict::First: return "first";
    case TimestampMonitor::Verdict::Duplicate: return "duplicate";
    case TimestampMonitor::Verdict::Rewind: return "rewind";
    case TimestampMonitor::Verdict::Gap: return "gap";
  }
  return "?";
}

std::string checkEvent(SensorEvent& e, int64_t* removed_points) {
  struct V {
    int64_t* removed;
    std::string operator()(LidarScan& s) const {
      std::string h = checkScanHeader(s);
      if (!h.empty()) return h;
      *removed = static_cast<int64_t>(removeNonFinitePoints(s));
      if (s.points.empty()) return "scan without finite points";
      return {};
    }
    std::string operator()(ImuSample& s) const { return checkImu(s); }
    std::string operator()(WheelOdom& w) const { return checkWheel(w); }
    std::string operator()(GpsFix& f) const { return checkGps(f); }
  };
  *removed_points = 0;
  return std::visit(V{removed_points}, e);
}

}  // namespace gcslam
