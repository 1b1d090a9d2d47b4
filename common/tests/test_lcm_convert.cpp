#include <gtest/gtest.h>

#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/se3.hpp"

using namespace gcslam;

TEST(LcmConvert, LidarScanRoundTrip) {
  LidarScan s;
  s.utime = 1317042651106324;
  s.frame_id = "velodyne";
  s.sweep_duration = 0.1035f;
  s.num_rings = 64;
  s.T_body_lidar.linear() = rotationYpr(0.01, -0.02, 0.03);
  s.T_body_lidar.translation() << 0.81, -0.32, 0.8;
  for (int i = 0; i < 100; ++i)
    s.points.push_back({0.1f * i, -0.2f * i, 0.01f * i, static_cast<float>(i), static_cast<int16_t>(i % 64), 0.001f * i});
  const LidarScan r = fromLcm(toLcm(s));
  EXPECT_EQ(r.utime, s.utime);
  EXPECT_EQ(r.frame_id, s.frame_id);
  EXPECT_EQ(r.num_rings, 64);
  EXPECT_FLOAT_EQ(r.sweep_duration, s.sweep_duration);
  EXPECT_TRUE(r.T_body_lidar.isApprox(s.T_body_lidar, 1e-12));
  ASSERT_EQ(r.points.size(), s.points.size());
  for (size_t i = 0; i < s.points.size(); ++i) {
    EXPECT_EQ(r.points[i].x, s.points[i].x);
    EXPECT_EQ(r.points[i].ring, s.points[i].ring);
    EXPECT_EQ(r.points[i].t, s.points[i].t);
  }
}

TEST(LcmConvert, ImuGpsWheelRoundTrip) {
  ImuSample imu;
  imu.utime = 5;
  imu.angular_velocity << 0.1, -0.2, 0.3;
  imu.specific_force << 0.5, 0.2, 9.8;
  const ImuSample ri = fromLcm(toLcm(imu));
  EXPECT_FALSE(ri.q_world_body.has_value());
  EXPECT_TRUE(ri.specific_force.isApprox(imu.specific_force));
  imu.q_world_body = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE(fromLcm(toLcm(imu)).q_world_body->isApprox(*imu.q_world_body));

  GpsFix f;
  f.utime = 6;
  f.fix_type = FixType::Float;
  f.latitude_deg = 49.0;
  f.longitude_deg = 8.4;
  f.altitude_m = 110;
  f.cov_enu << 0.1, 0.01, 0, 0.01, 0.2, 0, 0, 0, 0.4;
  f.heading_enu_rad = 0.7;
  f.heading_sigma_rad = 0.01;
  const GpsFix rf = fromLcm(toLcm(f));
  EXPECT_EQ(rf.fix_type, FixType::Float);
  EXPECT_TRUE(rf.cov_enu.isApprox(f.cov_enu));
  EXPECT_DOUBLE_EQ(*rf.heading_enu_rad, 0.7);

  WheelOdom w;
  w.utime = 7;
  w.linear_velocity << 1.5, 0, 0;
  w.angular_velocity << 0, 0, 0.2;
  EXPECT_TRUE(fromLcm(toLcm(w)).angular_velocity.isApprox(w.angular_velocity));
}

TEST(LcmConvert, RejectsInconsistentMessages) {
  LidarScan s;
  s.points.resize(3);
  auto m = toLcm(s);
  m.ring.pop_back();
  EXPECT_THROW(fromLcm(m), std::invalid_argument);
  auto g = toLcm(GpsFix{});
  g.fix_type = 9;
  EXPECT_THROW(fromLcm(g), std::invalid_argument);
}
