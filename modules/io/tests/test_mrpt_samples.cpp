// Reading rawlogs that MRPT itself wrote (Debian's mrpt-common samples): Velodyne scans held as
// raw packets, RTK GPS, and records we do not use. The figures asserted are those of the files.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "data_dir.hpp"
#include "gcslam/io/rawlog.hpp"

using namespace gcslam;

TEST(MrptSamples, VelodyneVlp16PacketsBecomePointsWithRingsAndTimes) {
  const auto path = testdata::dataDir() / "mrpt_common_samples/test_velodyne_VLP16.rawlog";
  GCSLAM_REQUIRE_DATA(path);
  io::RawlogReader r(path);
  std::vector<LidarScan> scans;
  while (auto e = r.next())
    if (auto* s = std::get_if<LidarScan>(&*e)) scans.push_back(*s);
  // One sweep recorded on 2018-02-26, decoded from its packets into 22,591 returns: both
  // firings of every block (MRPT 2.5.8 alone decodes the first, 11,305; docs/DECISIONS.md 61).
  ASSERT_EQ(scans.size(), 1u);
  const LidarScan& s = scans[0];
  EXPECT_EQ(s.utime, 1519637061085268);
  EXPECT_EQ(s.points.size(), 22591u);
  EXPECT_EQ(s.num_rings, 16);
  EXPECT_NEAR(s.sweep_duration, 0.098, 0.002);
  std::vector<int> per_ring(16, 0);
  float tmax = 0, rmin = 1e9f, rmax = 0;
  for (const auto& p : s.points) {
    ASSERT_GE(p.ring, 0);
    ASSERT_LT(p.ring, 16);
    ++per_ring[p.ring];
    EXPECT_GE(p.t, 0.0f);
    tmax = std::max(tmax, p.t);
    const float range = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
    rmin = std::min(rmin, range);
    rmax = std::max(rmax, range);
  }
  // Every laser returns (twice the 506 to 780 points each of the first firings alone); times
  // span the sweep; ranges within the VLP-16's (measured 2.4 to 108.3 m).
  for (int ring = 0; ring < 16; ++ring) EXPECT_GT(per_ring[ring], 900) << "ring " << ring;
  EXPECT_GT(tmax, 0.9f * s.sweep_duration);
  EXPECT_LE(tmax, s.sweep_duration + 1e-4f);
  EXPECT_GT(rmin, 2.0f);
  EXPECT_LT(rmax, 110.0f);
}

TEST(MrptSamples, RtkPathGivesGpsFixes) {
  const auto path = testdata::dataDir() / "mrpt_common_samples/test_rtk_path.rawlog";
  GCSLAM_REQUIRE_DATA(path);
  io::RawlogReader r(path);
  int fixes = 0;
  std::map<FixType, int> by_type;
  int64_t first = 0, last = 0;
  while (auto e = r.next()) {
    auto* g = std::get_if<GpsFix>(&*e);
    if (!g) continue;
    if (fixes++ == 0) first = g->utime;
    last = g->utime;
    ++by_type[g->fix_type];
    // A vehicle with RTK receivers in Malaga (2008-11-09).
    EXPECT_NEAR(g->latitude_deg, 36.716, 0.01);
    EXPECT_NEAR(g->longitude_deg, -4.474, 0.01);
    EXPECT_NEAR(g->altitude_m, 48.5, 5.0);
    // The covariance comes from the fix type scaled by the GGA's HDOP (RTK fixed: 2 cm x HDOP
    // horizontal, twice that vertical); the receivers report HDOP 0.8 to 1.4 here.
    if (g->fix_type == FixType::Fixed) {
      const double sh = std::sqrt(g->cov_enu(0, 0));
      EXPECT_GT(sh, 0.02 * 0.5);
      EXPECT_LT(sh, 0.02 * 3.0);
      EXPECT_NEAR(g->cov_enu(2, 2), 4 * g->cov_enu(0, 0), 1e-12);
      EXPECT_DOUBLE_EQ(g->cov_enu(1, 1), g->cov_enu(0, 0));
    }
    EXPECT_GT(g->cov_enu(0, 0), 0) << "a covariance is always set";
  }
  EXPECT_EQ(fixes, 691);
  EXPECT_GT(by_type[FixType::Fixed], fixes / 2);
  EXPECT_GT(last - first, 60'000'000) << "more than a minute of fixes";
}

TEST(MrptSamples, UnusedObservationTypesAreSkippedNotFatal) {
  // One record, a rotating-scan observation this version does not read: skipped and counted,
  // no event, no error.
  const auto path = testdata::dataDir() / "mrpt_common_samples/rot_scan_velodyne.rawlog";
  GCSLAM_REQUIRE_DATA(path);
  io::RawlogReader r(path);
  int events = 0;
  while (r.next()) ++events;
  EXPECT_EQ(events, 0);
  EXPECT_EQ(r.recordIndex(), 1);
  EXPECT_EQ(r.skipped(), 1);
}
