// Reading rawlogs that MRPT itself wrote (Debian's mrpt-common samples): Velodyne scans held as
// raw packets, RTK GPS, and records we do not use.
#include <gtest/gtest.h>

#include "data_dir.hpp"
#include "gcslam/io/rawlog.hpp"

using namespace gcslam;

TEST(MrptSamples, VelodyneVlp16PacketsBecomePointsWithRingsAndTimes) {
  const auto path = testdata::dataDir() / "mrpt_common_samples/test_velodyne_VLP16.rawlog";
  GCSLAM_REQUIRE_DATA(path);
  io::RawlogReader r(path);
  int scans = 0;
  while (auto e = r.next()) {
    auto* s = std::get_if<LidarScan>(&*e);
    if (!s) continue;
    ++scans;
    ASSERT_GT(s->points.size(), 1000u);
    EXPECT_EQ(s->num_rings, 16);
    float tmax = 0;
    for (const auto& p : s->points) {
      EXPECT_GE(p.ring, 0);
      EXPECT_LT(p.ring, 16);
      EXPECT_GE(p.t, 0.0f);
      tmax = std::max(tmax, p.t);
    }
    EXPECT_GT(tmax, 0.01f) << "per-point times span the sweep";
    EXPECT_LT(tmax, 0.2f);
  }
  EXPECT_GE(scans, 1);
}

TEST(MrptSamples, RtkPathGivesGpsFixes) {
  const auto path = testdata::dataDir() / "mrpt_common_samples/test_rtk_path.rawlog";
  GCSLAM_REQUIRE_DATA(path);
  io::RawlogReader r(path);
  int fixes = 0;
  while (auto e = r.next()) {
    if (auto* g = std::get_if<GpsFix>(&*e)) {
      ++fixes;
      EXPECT_TRUE(std::abs(g->latitude_deg) <= 90 && std::abs(g->latitude_deg) > 1e-6);
      EXPECT_GT(g->cov_enu(0, 0), 0) << "a covariance is always set";
    }
  }
  EXPECT_GT(fixes, 10);
}

TEST(MrptSamples, UnusedObservationTypesAreSkippedNotFatal) {
  const auto path = testdata::dataDir() / "mrpt_common_samples/rot_scan_velodyne.rawlog";
  GCSLAM_REQUIRE_DATA(path);
  io::RawlogReader r(path);
  while (r.next()) {
  }
  EXPECT_GT(r.recordIndex(), 0);
}
