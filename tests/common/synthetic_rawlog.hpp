#pragma once
// A small synthetic recording for the whole-stack tests: IMU at 100 Hz (a slow yaw and a
// forward acceleration ramp), a scan every tenth IMU sample (points on a 10 m cylinder, 16
// rings, times across the sweep), GPS fixes every `imu_per_gps` IMU samples.
#include <cmath>
#include <filesystem>

#include "gcslam/io/rawlog.hpp"

namespace gcslam::testdata {

struct SyntheticLog {
  int scans = 20;
  int points_per_scan = 2000;
  int imu_per_gps = 100;
  FixType fix = FixType::Fixed;
  double gps_variance_m2 = 1e-4;  ///< [m^2] per axis
};

inline std::filesystem::path writeSyntheticRawlog(const std::filesystem::path& path, const SyntheticLog& o = {}) {
  constexpr int kImuPerScan = 10;
  constexpr int64_t kImuPeriodUs = 10'000, kT0 = 1600000000000000;
  io::RawlogWriter w(path);
  for (int k = 0; k < o.scans * kImuPerScan; ++k) {
    ImuSample imu;
    imu.utime = kT0 + k * kImuPeriodUs;
    imu.specific_force << 0.01 * k, 0, 9.81;
    imu.angular_velocity << 0, 0, 0.1;
    w.write(imu);
    if (k % kImuPerScan == 0) {
      LidarScan s;
      s.utime = imu.utime + 500;
      s.frame_id = "lidar";
      for (int i = 0; i < o.points_per_scan; ++i)
        s.points.push_back({static_cast<float>(10 * std::cos(i * 0.00314)),
                            static_cast<float>(10 * std::sin(i * 0.00314)),
                            static_cast<float>(i % 16) * 0.1f, 5, static_cast<int16_t>(i % 16),
                            0.1f * i / o.points_per_scan});
      w.write(s);
    }
    if (k % o.imu_per_gps == 0) {
      GpsFix g;
      g.utime = imu.utime + 700;
      g.fix_type = o.fix;
      g.latitude_deg = 49;
      g.longitude_deg = 8;
      g.cov_enu = Eigen::Matrix3d::Identity() * o.gps_variance_m2;
      w.write(g);
    }
  }
  w.close();
  return path;
}

}  // namespace gcslam::testdata
