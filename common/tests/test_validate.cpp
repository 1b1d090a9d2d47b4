#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "gcslam/common/validate.hpp"

using namespace gcslam;

TEST(Validate, RemovesNonFinitePoints) {
  LidarScan s;
  s.points = {{1, 2, 3, 0, 0, 0},
              {NAN, 0, 0, 0, 0, 0},
              {0, std::numeric_limits<float>::infinity(), 0, 0, 0, 0},
              {1, 1, 1, 5, 1, NAN},
              {4, 5, 6, 1, 2, 0.05f}};
  EXPECT_EQ(removeNonFinitePoints(s), 3u);
  ASSERT_EQ(s.points.size(), 2u);
  EXPECT_FLOAT_EQ(s.points[1].x, 4);
}

TEST(Validate, ChecksSamples) {
  ImuSample imu;
  imu.specific_force << 0, 0, 9.81;
  EXPECT_EQ(checkImu(imu), "");
  imu.angular_velocity.x() = NAN;
  EXPECT_NE(checkImu(imu), "");
  GpsFix f;
  f.latitude_deg = 49;
  f.longitude_deg = 8;
  EXPECT_EQ(checkGps(f), "");
  f.latitude_deg = 91;
  EXPECT_NE(checkGps(f), "");
  LidarScan s;
  EXPECT_EQ(checkScanHeader(s), "");
  s.T_body_lidar.linear() *= 2.0;
  EXPECT_NE(checkScanHeader(s), "");
}

TEST(Validate, TimestampMonitor) {
  TimestampMonitor m(100000);
  using V = TimestampMonitor::Verdict;
  EXPECT_EQ(m.check(1000), V::First);
  EXPECT_EQ(m.check(2000), V::Ok);
  EXPECT_EQ(m.check(2000), V::Duplicate);
  EXPECT_EQ(m.check(1500), V::Rewind);
  EXPECT_EQ(m.last(), 2000);  // rewinds are not accepted
  EXPECT_EQ(m.check(500000), V::Gap);
  EXPECT_EQ(m.check(500001), V::Ok);
  EXPECT_EQ(m.rewinds(), 1);
  EXPECT_EQ(m.duplicates(), 1);
  EXPECT_EQ(m.gaps(), 1);
}
