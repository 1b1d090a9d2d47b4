#include <gtest/gtest.h>

#include <climits>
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
  imu.utime = 1'700'000'000'000'000;
  imu.specific_force << 0, 0, 9.81;
  EXPECT_EQ(checkImu(imu), "");
  imu.angular_velocity.x() = NAN;
  EXPECT_NE(checkImu(imu), "");
  GpsFix f;
  f.utime = 1'700'000'000'000'000;
  f.latitude_deg = 49;
  f.longitude_deg = 8;
  EXPECT_EQ(checkGps(f), "");
  f.latitude_deg = 91;
  EXPECT_NE(checkGps(f), "");
  LidarScan s;
  s.utime = 1'700'000'000'000'000;
  EXPECT_EQ(checkScanHeader(s), "");
  s.T_body_lidar.linear() *= 2.0;
  EXPECT_NE(checkScanHeader(s), "");
}

TEST(Validate, AbsurdTimestampsAreRefused) {
  // Defect: a scan stamped at 0, INT64_MAX or 29,000 years ahead became a pose.
  LidarScan s;
  for (int64_t t : {int64_t{0}, int64_t{-5}, INT64_MAX, int64_t{1'700'000'000'000'000} + int64_t{29000} * 31'557'600'000'000}) {
    s.utime = t;
    EXPECT_NE(checkScanHeader(s), "") << t;
    EXPECT_NE(checkUtime(t), "") << t;
  }
  EXPECT_EQ(checkUtime(1), "");  // the simulator and tests count from small times
  EXPECT_EQ(checkUtime(1'700'000'000'000'000), "");
}

TEST(Validate, RotationsAreCheckedNotTakenAsGiven) {
  EXPECT_EQ(checkRotation(Eigen::Matrix3d::Identity(), 1e-6), "");
  EXPECT_NE(checkRotation(Eigen::Matrix3d::Zero(), 1e-3), "");  // an all-zero calibration
  EXPECT_NE(checkRotation(-Eigen::Matrix3d::Identity(), 1e-3), "");  // a reflection
  Eigen::Matrix3d nan = Eigen::Matrix3d::Identity();
  nan(1, 2) = NAN;
  EXPECT_NE(checkRotation(nan, 1e-3), "");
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
