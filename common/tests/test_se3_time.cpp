#include <gtest/gtest.h>
#include <mrpt/poses/CPose3D.h>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/time.hpp"

using namespace gcslam;

TEST(Se3, MrptEigenRoundTripAndComposition) {
  const mrpt::poses::CPose3D a(1.0, -2.0, 3.0, 0.3, -0.2, 0.1);  // yaw, pitch, roll
  const mrpt::poses::CPose3D b(-0.5, 0.25, 2.0, -1.0, 0.4, 0.7);
  const Eigen::Isometry3d Ta = toEigen(a), Tb = toEigen(b);
  EXPECT_TRUE(Ta.isApprox(toEigen(toMrpt(Ta)), 1e-12));
  mrpt::poses::CPose3D ab;
  ab.composeFrom(a, b);
  EXPECT_TRUE((Ta * Tb).isApprox(toEigen(ab), 1e-12));
  EXPECT_TRUE(Ta.linear().isApprox(rotationYpr(0.3, -0.2, 0.1), 1e-12));
}

TEST(Se3, QwxyzLayout) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.5, Eigen::Vector3d(1, 2, 3).normalized()));
  double wxyz[4];
  toQwxyz(q, wxyz);
  EXPECT_DOUBLE_EQ(wxyz[0], q.w());
  EXPECT_DOUBLE_EQ(wxyz[3], q.z());
  toQwxyz(Eigen::Quaterniond(-q.coeffs()), wxyz);  // same rotation, other sign
  EXPECT_GT(wxyz[0], 0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() << 4, 5, 6;
  double p[3];
  toPositionQwxyz(T, p, wxyz);
  EXPECT_TRUE(fromPositionQwxyz(p, wxyz).isApprox(T, 1e-12));
  EXPECT_NEAR(rotationAngle(T.linear()), 0.5, 1e-12);
}

TEST(Time, MrptClockRoundTrip) {
  for (int64_t u : {int64_t{0}, int64_t{1317042651175862}, int64_t{-5}, int64_t{123}}) {
    EXPECT_EQ(toUtime(fromUtime(u)), u);
  }
  EXPECT_EQ(secondsToUtime(1.0000004), 1000000);
  EXPECT_EQ(secondsToUtime(-0.5), -500000);
}

TEST(Time, ParsesKittiTimestamps) {
  // 2011-09-26 13:10:51 UTC = 1317042651 s.
  EXPECT_EQ(parseDateTimeUtc("2011-09-26 13:10:51.158069617"), 1317042651158070);
  EXPECT_EQ(parseDateTimeUtc("2011-09-26 13:10:51"), 1317042651000000);
  EXPECT_THROW(parseDateTimeUtc("2011-09-26"), std::invalid_argument);
  EXPECT_THROW(parseDateTimeUtc("2011-13-26 13:10:51.1"), std::invalid_argument);
  EXPECT_THROW(parseDateTimeUtc("2011-09-26 13:10:5x.1"), std::invalid_argument);
}
