#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "data_dir.hpp"
#include "gcslam/common/elevation.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/io/import.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/io/rawlog.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

TEST(Kitti, Drive0013ScansOxtsAndReference) {
  const fs::path drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  io::KittiDrive d(drive);
  ASSERT_EQ(d.numScans(), 144u);
  ASSERT_EQ(d.oxts().size(), 144u);
  // calib_imu_to_velo: T = (-0.81, 0.32, -0.80) maps IMU into Velodyne, so the LiDAR sits
  // about 0.8 m above and 0.81 m ahead of... in the IMU frame: T_imu_velo = inverse.
  EXPECT_NEAR(d.T_body_lidar().translation().z(), 0.80, 0.02);
  EXPECT_NEAR(d.T_body_lidar().translation().x(), 0.81, 0.02);

  for (size_t i : {size_t{0}, size_t{71}, size_t{120}, size_t{143}}) {
    const LidarScan s = d.readScan(i);
    // Point count equals the decompressed file size / 16 (4 float32 per point).
    const auto bytes = io::readXzFile(d.scanFile(i));
    EXPECT_EQ(s.points.size(), bytes.size() / 16);
    EXPECT_GT(s.points.size(), 100000u);
    EXPECT_EQ(s.num_rings, 64);
    EXPECT_NEAR(s.sweep_duration, 0.1035, 0.003);
    // Per-point time: within the sweep, and along each ring in storage order it decreases
    // (azimuth increases, the sensor turns clockwise) except for one wrap from start to end.
    std::vector<int> wraps(64, 0), count(64, 0);
    float prev_t = -1;
    int prev_ring = -1;
    for (const auto& p : s.points) {
      ASSERT_GE(p.t, 0.0f);
      ASSERT_LE(p.t, s.sweep_duration);
      ASSERT_GE(p.ring, 0);
      ASSERT_LT(p.ring, 64);
      if (p.ring == prev_ring && p.t > prev_t + 0.5f * s.sweep_duration) {
        ++wraps[p.ring];
      } else if (p.ring == prev_ring) {
        EXPECT_LE(p.t, prev_t + 2e-4f);
      }
      ++count[p.ring];
      prev_t = p.t;
      prev_ring = p.ring;
    }
    int rings_used = 0;
    for (int r = 0; r < 64; ++r) {
      if (count[r] == 0) continue;
      ++rings_used;
      EXPECT_LE(wraps[r], 1) << "ring " << r << " of scan " << i;
    }
    EXPECT_GE(rings_used, 55) << "ring detection found too few rings in scan " << i;
    // Each ring is the right laser: its median elevation is that laser's (the HDL-64E's
    // beams are 0.3-0.6 deg apart; vehicle pitch moves them by about 0.3 deg).
    static const double kElev[64] = {
        -23.6, -23.1, -22.6, -22.0, -21.5, -21.1, -20.6, -20.0, -19.5, -19.0, -18.5, -18.1,
        -17.6, -17.2, -16.6, -16.1, -15.5, -15.1, -14.6, -14.2, -13.6, -13.1, -12.6, -12.15,
        -11.7, -11.27, -10.76, -10.15, -9.68, -9.29, -8.82, -8.30, -7.65, -7.28, -7.01, -6.66,
        -6.32, -6.07, -5.76, -5.44, -5.10, -4.79, -4.49, -4.19, -3.90, -3.58, -3.33, -2.98,
        -2.71, -2.36, -2.04, -1.69, -1.34, -0.99, -0.69, -0.30, 0.05, 0.43, 0.71, 1.10, 1.41,
        1.85, 2.14, 2.30};
    std::vector<std::vector<double>> el(64);
    for (const auto& p : s.points)
      el[p.ring].push_back(std::atan2(p.z, std::hypot(p.x, p.y)) * 180 / M_PI);
    // Each ring is the right laser. The tolerance, 0.25 deg, is half the lower block's beam
    // spacing (0.5 deg) and three quarters of the upper block's (0.33 deg): a ring assigned
    // one laser off fails it. Measured: 100 %, 98 % and 100 % of the rings of scans 0, 71 and
    // 143 within it; 80 % of scan 120's, whose top lasers see trees at short range and sit up
    // to 0.95 deg high (the lasers' parallax on the sensor head). And the rings are in
    // elevation order: each checked ring's median above the one below it.
    int matched = 0, checked = 0, ordered = 0, pairs = 0;
    double prev_median = -90;
    for (int r = 0; r < 64; ++r) {
      if (el[r].size() < 500) continue;
      std::nth_element(el[r].begin(), el[r].begin() + el[r].size() / 2, el[r].end());
      const double median = el[r][el[r].size() / 2];
      ++checked;
      // The table was measured on the stored points; readScan raises them by 0.205 deg.
      if (std::abs(median - io::kKittiVerticalCorrectionDeg - kElev[r]) < 0.25) ++matched;
      if (checked > 1) {
        ++pairs;
        ordered += median > prev_median;
      }
      prev_median = median;
    }
    EXPECT_GE(matched, checked * 3 / 4) << "scan " << i;
    EXPECT_GE(ordered, pairs - 1) << "scan " << i;  // measured: all, and 62 of 63 on scan 120
  }

  const ImuSample imu = d.imu(0);
  EXPECT_NEAR(imu.specific_force.norm(), 9.81, 0.3);
  EXPECT_GT(imu.specific_force.z(), 9.0) << "accelerometer reads +g up at rest";
  const GpsFix gps = d.gps(0);
  EXPECT_NEAR(gps.latitude_deg, 49.0, 0.1);
  EXPECT_NE(gps.fix_type, FixType::None);

  const auto ref = d.referenceTrajectory();
  ASSERT_EQ(ref.size(), 144u);
  EXPECT_NEAR(pathLength(ref), 173.0, 2.0);
  EXPECT_LT(ref.front().T.translation().norm(), 1e-9);
}

TEST(Kitti, ImportWritesRawlogAndReference) {
  const fs::path drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  const fs::path out = fs::temp_directory_path() / "gcslam_kitti_test.rawlog";
  io::KittiSource src(drive);
  const auto s = io::writeRawlog(src, out);
  EXPECT_EQ(s.scans, 144);
  EXPECT_EQ(s.imu, 144);
  EXPECT_EQ(s.gps, 144);
  // Read back: the same counts, events in timestamp order.
  io::RawlogReader r(out);
  int64_t scans = 0, imu = 0, gps = 0, last = INT64_MIN, points = 0;
  while (auto e = r.next()) {
    EXPECT_GE(eventUtime(*e), last);
    last = eventUtime(*e);
    if (auto* sc = std::get_if<LidarScan>(&*e)) {
      ++scans;
      points += static_cast<int64_t>(sc->points.size());
    } else if (std::holds_alternative<ImuSample>(*e)) {
      ++imu;
    } else if (std::holds_alternative<GpsFix>(*e)) {
      ++gps;
    }
  }
  EXPECT_EQ(scans, 144);
  EXPECT_EQ(imu, 144);
  EXPECT_EQ(gps, 144);
  EXPECT_EQ(points, s.points);
  fs::remove(out);
}

TEST(Kitti, GroundTruthAtScanTimes) {
  const fs::path drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  io::KittiSource src(drive);
  const auto gt = src.groundTruth();
  ASSERT_TRUE(gt.has_value());
  ASSERT_EQ(gt->size(), 144u);
  for (size_t i = 0; i < gt->size(); ++i) EXPECT_EQ((*gt)[i].utime, src.drive().scanStartUtime(i));
  // The first scan starts 70 ms before the first OXTS record: extrapolated, not clamped.
  EXPECT_NEAR(pathLength(*gt), 172.9, 1.0);
  EXPECT_GT(((*gt)[1].T.translation() - (*gt)[0].T.translation()).norm(), 0.9);
  // Interpolation itself: halfway between two poses.
  std::vector<StampedPose> t(2);
  t[0].utime = 0;
  t[1].utime = 100;
  t[1].T.translation() << 2, 0, 0;
  t[1].T.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const auto m = io::interpolatePose(t, 50);
  EXPECT_NEAR(m.T.translation().x(), 1.0, 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(m.T.linear()).angle(), 0.2, 1e-12);
  // Extrapolated by up to one interval at either end, clamped beyond.
  const auto before = io::interpolatePose(t, -50);
  EXPECT_NEAR(before.T.translation().x(), -1.0, 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(before.T.linear()).angle(), 0.2, 1e-12);
  EXPECT_NEAR(io::interpolatePose(t, 150).T.translation().x(), 3.0, 1e-12);
  EXPECT_NEAR(io::interpolatePose(t, -500).T.translation().x(), -2.0, 1e-12);
  EXPECT_NEAR(io::interpolatePose(t, 900).T.translation().x(), 4.0, 1e-12);
}

TEST(Kitti, VelocityTrackFollowsThePositions) {
  const fs::path drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  io::KittiDrive d(drive);
  const auto ref = d.referenceTrajectory();
  const auto vel = d.velocityTrack();
  ASSERT_EQ(vel.size(), ref.size());
  for (size_t i = 0; i < vel.size(); i += 20) {
    EXPECT_EQ(vel[i].utime, ref[i].utime);
    EXPECT_TRUE(vel[i].T.linear().isApprox(ref[i].T.linear(), 1e-12));
  }
  // Measured: 172.52 m against the positions' 172.87 m, and 0.4 m apart at the end (after
  // 173 m); east/north swapped or a sign wrong would put it tens of metres off.
  EXPECT_LT(vel.front().T.translation().norm(), 1e-9);
  EXPECT_NEAR(pathLength(vel), pathLength(ref), 0.01 * pathLength(ref));
  EXPECT_LT((vel.back().T.translation() - ref.back().T.translation()).norm(), 1.0);
  io::KittiSource src(drive);
  const auto at_scans = src.velocityReference();
  ASSERT_EQ(at_scans.size(), 144u);
  EXPECT_EQ(at_scans[5].utime, src.drive().scanStartUtime(5));
}

TEST(Kitti, VerticalAngleCorrectionRaisesEveryPoint) {
  std::vector<LidarPoint> pts = {{10, 0, 0, 0, 0, 0}, {0, -5, -1, 0, 0, 0}, {3, 4, 2, 0, 0, 0}};
  auto before = pts;
  raiseElevation(pts, 0.205 * M_PI / 180);
  for (size_t i = 0; i < pts.size(); ++i) {
    const auto& a = before[i];
    const auto& b = pts[i];
    const double ea = std::atan2(a.z, std::hypot(a.x, a.y)), eb = std::atan2(b.z, std::hypot(b.x, b.y));
    EXPECT_NEAR((eb - ea) * 180 / M_PI, 0.205, 1e-4);
    EXPECT_NEAR(std::atan2(b.y, b.x), std::atan2(a.y, a.x), 1e-6);  // azimuth unchanged
    EXPECT_NEAR(std::sqrt(b.x * b.x + b.y * b.y + b.z * b.z), std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z), 1e-4);
  }
}

TEST(Kitti, MissingPiecesAreNamed) {
  const fs::path empty = fs::temp_directory_path() / "gcslam_empty_drive";
  fs::create_directories(empty);
  try {
    io::KittiDrive d(empty);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("velodyne_points/data"), std::string::npos) << e.what();
  }
}

TEST(Kitti, ADriveMissingScanFilesKeepsTheOthersAtTheirOwnTimesAndNamesTheGap) {
  const fs::path drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  // The drive with scans 5 and 40-41 gone: every other file linked, the calibration beside it.
  const fs::path copy = fs::temp_directory_path() / "gcslam_kitti_gap" / drive.filename();
  fs::remove_all(copy.parent_path());
  fs::create_directories(copy / "velodyne_points" / "data");
  fs::create_directory_symlink(drive / "oxts", copy / "oxts");
  fs::create_symlink(drive.parent_path() / "calib_imu_to_velo.txt", copy.parent_path() / "calib_imu_to_velo.txt");
  for (const char* t : {"timestamps.txt", "timestamps_start.txt", "timestamps_end.txt"})
    fs::create_symlink(drive / "velodyne_points" / t, copy / "velodyne_points" / t);
  io::KittiDrive whole(drive);
  for (size_t i = 0; i < whole.numScans(); ++i)
    if (i != 5 && i != 40 && i != 41)
      fs::create_symlink(whole.scanFile(i), copy / "velodyne_points" / "data" / whole.scanFile(i).filename());
  io::KittiDrive d(copy);
  ASSERT_EQ(d.numScans(), whole.numScans() - 3);
  EXPECT_EQ(d.scanStartUtime(4), whole.scanStartUtime(4));
  EXPECT_EQ(d.scanStartUtime(5), whole.scanStartUtime(6)) << "matched by the index in the name";
  EXPECT_EQ(d.scanStartUtime(38), whole.scanStartUtime(39));
  EXPECT_EQ(d.scanStartUtime(39), whole.scanStartUtime(42));
  ASSERT_EQ(d.scanDamage().size(), 2u);
  EXPECT_EQ(d.scanDamage()[0].location, "scan 5");
  EXPECT_EQ(d.scanDamage()[1].location, "scans 40 to 41");
  // The source reads what is there and reports the gap as damage (a partial import).
  io::KittiSource src(copy);
  size_t scans = 0;
  while (const auto e = src.next()) scans += std::holds_alternative<LidarScan>(*e);
  EXPECT_EQ(scans, whole.numScans() - 3);
  EXPECT_GE(src.damage().size(), 2u);
  fs::remove_all(copy.parent_path());
}

TEST(Kitti, RingAndTimeOnSyntheticSweep) {
  // Four lasers (HDL-64E rings 23..20) stored top first, each a full clockwise turn in
  // increasing azimuth order, cut at -1.5 rad as KITTI's files are; the other 60 are missing.
  const double elev_deg[4] = {-12.15, -12.6, -13.1, -13.6};
  std::vector<LidarPoint> pts;
  const double cut = -1.5;
  for (int seg = 0; seg < 4; ++seg) {
    const double elev = elev_deg[seg] * M_PI / 180.0;
    for (int k = 0; k < 2000; ++k) {
      const double az = cut + 2 * M_PI * (k + 0.5) / 2000.0;
      const double r = 10;
      pts.push_back({static_cast<float>(r * std::cos(elev) * std::cos(az)),
                     static_cast<float>(r * std::cos(elev) * std::sin(az)),
                     static_cast<float>(r * std::sin(elev)), 0, -1, 0});
    }
  }
  io::kittiPointTimesAndRings(pts, 0.1f);
  for (size_t i = 0; i < pts.size(); ++i) {
    ASSERT_EQ(pts[i].ring, 23 - static_cast<int>(i / 2000)) << i;
    const double az = std::atan2(pts[i].y, pts[i].x);
    EXPECT_NEAR(pts[i].t, 0.1 * (M_PI - az) / (2 * M_PI), 1e-6);
  }
}
