#include <gtest/gtest.h>

#include <mrpt/io/CFileGZOutputStream.h>
#include <mrpt/obs/CActionCollection.h>
#include <mrpt/obs/CActionRobotMovement2D.h>
#include <mrpt/obs/CObservation2DRangeScan.h>
#include <mrpt/obs/CObservationIMU.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/serialization/CArchive.h>

#include <filesystem>
#include <fstream>
#include <optional>

#include "gcslam/common/se3.hpp"
#include "gcslam/io/import.hpp"
#include "gcslam/io/rawlog.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

namespace {
std::vector<SensorEvent> sampleEvents() {
  std::vector<SensorEvent> v;
  LidarScan s;
  s.utime = 1317042651106324;
  s.frame_id = "velodyne";
  s.sweep_duration = 0.1035f;
  s.T_body_lidar.linear() = rotationYpr(0.01, 0.002, -0.003);
  s.T_body_lidar.translation() << 0.81, -0.32, 0.80;
  for (int i = 0; i < 1000; ++i)
    s.points.push_back({0.01f * i, -5.0f + 0.002f * i, 1.0f, static_cast<float>(i % 256),
                        static_cast<int16_t>(i % 64), 0.1035f * i / 1000});
  v.push_back(s);
  ImuSample imu;
  imu.utime = s.utime + 100;
  imu.angular_velocity << 0.01, -0.02, 0.3;
  imu.specific_force << 0.2, -0.1, 9.81;
  imu.q_world_body = Eigen::Quaterniond(Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitZ()));
  v.push_back(imu);
  GpsFix g;
  g.utime = s.utime + 200;
  g.fix_type = FixType::Fixed;
  g.num_satellites = 14;
  g.latitude_deg = 49.01123456789;
  g.longitude_deg = 8.43211234567;
  g.altitude_m = 114.25;
  g.cov_enu = Eigen::Vector3d(0.0004, 0.0009, 0.0025).asDiagonal();
  g.heading_enu_rad = 0.6;
  v.push_back(g);
  WheelOdom w;
  w.utime = s.utime + 300;
  w.linear_velocity << 1.25, 0.05, 0;
  w.angular_velocity << 0, 0, -0.1;
  v.push_back(w);
  return v;
}
}  // namespace

TEST(Rawlog, WriteReadRoundTripKeepsPerPointTimeAndRing) {
  const fs::path path = fs::temp_directory_path() / "gcslam_roundtrip.rawlog";
  const auto events = sampleEvents();
  fs::remove(path);
  {
    io::RawlogWriter w(path);
    for (const auto& e : events) w.write(e);
    EXPECT_FALSE(fs::exists(path)) << "output appears only on close()";
    w.close();
  }
  ASSERT_TRUE(fs::exists(path));
  io::RawlogReader r(path);
  std::vector<SensorEvent> back;
  while (auto e = r.next()) back.push_back(*e);
  ASSERT_EQ(back.size(), events.size());

  const auto& s0 = std::get<LidarScan>(events[0]);
  const auto& s1 = std::get<LidarScan>(back[0]);
  EXPECT_EQ(s1.utime, s0.utime);
  EXPECT_EQ(s1.frame_id, "velodyne");
  // MRPT does not serialise the sweep end: it comes back as the latest point time.
  EXPECT_NEAR(s1.sweep_duration, s0.points.back().t, 1e-6);
  EXPECT_EQ(s1.num_rings, 64);
  EXPECT_TRUE(s1.T_body_lidar.isApprox(s0.T_body_lidar, 1e-9));
  ASSERT_EQ(s1.points.size(), s0.points.size());
  for (size_t i = 0; i < s0.points.size(); ++i) {
    EXPECT_EQ(s1.points[i].x, s0.points[i].x);
    EXPECT_EQ(s1.points[i].ring, s0.points[i].ring);
    EXPECT_NEAR(s1.points[i].t, s0.points[i].t, 1e-7) << i;  // 100 ns ticks
    EXPECT_EQ(s1.points[i].intensity, s0.points[i].intensity);
  }
  const auto& i1 = std::get<ImuSample>(back[1]);
  EXPECT_TRUE(i1.specific_force.isApprox(std::get<ImuSample>(events[1]).specific_force));
  ASSERT_TRUE(i1.q_world_body.has_value());
  EXPECT_TRUE(i1.q_world_body->isApprox(*std::get<ImuSample>(events[1]).q_world_body, 1e-12));
  const auto& g0 = std::get<GpsFix>(events[2]);
  const auto& g1 = std::get<GpsFix>(back[2]);
  EXPECT_EQ(g1.fix_type, FixType::Fixed);
  EXPECT_EQ(g1.num_satellites, 14);
  EXPECT_DOUBLE_EQ(g1.latitude_deg, g0.latitude_deg);
  EXPECT_DOUBLE_EQ(g1.altitude_m, g0.altitude_m);
  EXPECT_NEAR(g1.cov_enu(0, 0), 0.0004, 1e-9);
  EXPECT_NEAR(g1.cov_enu(2, 2), 0.0025, 1e-9);
  ASSERT_TRUE(g1.heading_enu_rad.has_value());
  EXPECT_NEAR(*g1.heading_enu_rad, 0.6, 1e-12);
  const auto& w1 = std::get<WheelOdom>(back[3]);
  EXPECT_DOUBLE_EQ(w1.linear_velocity.x(), 1.25);
  EXPECT_DOUBLE_EQ(w1.angular_velocity.z(), -0.1);
}

TEST(Rawlog, CorruptFileNamesFileAndRecord) {
  const fs::path good = fs::temp_directory_path() / "gcslam_good.rawlog";
  {
    io::RawlogWriter w(good, 0);
    for (int k = 0; k < 3; ++k)
      for (const auto& e : sampleEvents()) w.write(e);
    w.close();
  }
  // Cut the uncompressed file in the middle of a record.
  const fs::path cut = fs::temp_directory_path() / "gcslam_cut.rawlog";
  {
    std::ifstream in(good, std::ios::binary);
    std::string all((std::istreambuf_iterator<char>(in)), {});
    std::ofstream out(cut, std::ios::binary);
    out << all.substr(0, all.size() * 2 / 3);
  }
  io::RawlogReader r(cut);
  int n = 0;
  try {
    while (r.next()) ++n;
    FAIL() << "expected an error for the truncated record";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("gcslam_cut.rawlog"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("record"), std::string::npos) << e.what();
  }
  EXPECT_GT(n, 3) << "events before the damage are still delivered";
  EXPECT_THROW(io::RawlogReader(fs::temp_directory_path() / "gcslam_nope.rawlog"),
               std::runtime_error);
}

TEST(Rawlog, ReferencePathNaming) {
  EXPECT_EQ(io::referencePathFor("a/b.rawlog"), fs::path("a/b.gt.tum"));
  EXPECT_EQ(io::referencePathFor("b.rawlog.gz"), fs::path("b.gt.tum"));
  EXPECT_EQ(io::referencePathFor("c"), fs::path("c.gt.tum"));
}

TEST(Rawlog, ATruncatedLastRecordKeepsEveryRecordBeforeIt) {
  // Defect: a rawlog cut in its last record ended with an error and nothing used.
  const fs::path good = fs::temp_directory_path() / "gcslam_trunc_good.rawlog";
  {
    io::RawlogWriter w(good, 1);  // gzip, as rawlogs are written
    for (int k = 0; k < 20; ++k)
      for (auto e : sampleEvents()) {
        std::visit([&](auto& x) { x.utime += 100'000LL * k; }, e);
        w.write(e);
      }
    w.close();
  }
  std::string all;
  {
    std::ifstream in(good, std::ios::binary);
    all.assign((std::istreambuf_iterator<char>(in)), {});
  }
  const fs::path cut = fs::temp_directory_path() / "gcslam_trunc_cut.rawlog";
  std::ofstream(cut, std::ios::binary) << all.substr(0, all.size() - 40);  // inside the last records
  io::RawlogReader r(cut);
  int n = 0;
  std::optional<io::DamagedInput> damage;
  try {
    while (r.next()) ++n;
  } catch (const io::DamagedInput& d) {
    damage = d;
  }
  ASSERT_TRUE(damage) << "the cut must be reported";
  EXPECT_GE(n, 76);  // of 80: only the records the cut reached are lost
  EXPECT_NE(damage->damage.problem.find("truncated"), std::string::npos) << damage->damage.problem;
  EXPECT_EQ(damage->damage.file, cut.string());
  // The importer keeps the good part.
  io::RawlogReader again(cut);
  const auto s = io::writeRawlog(again, fs::temp_directory_path() / "gcslam_trunc_kept.rawlog");
  EXPECT_EQ(s.scans + s.imu + s.gps + s.wheel, n);
  ASSERT_EQ(s.damage.size(), 1u);
  fs::remove(good);
  fs::remove(cut);
  fs::remove(fs::temp_directory_path() / "gcslam_trunc_kept.rawlog");
}

TEST(Rawlog, TheActionsAndSensoryFrameLayoutIsReadAndUnusedClassesAreCounted) {
  // Defect: a rawlog of 2D laser scans and odometry (MRPT's older layout) ran to "0 scans" in
  // silence. Written here as MRPT's rawlog-grabber wrote it: CActionCollection, CSensoryFrame.
  const fs::path p = fs::temp_directory_path() / "gcslam_sf_layout.rawlog";
  {
    mrpt::io::CFileGZOutputStream out(p.string());
    auto arch = mrpt::serialization::archiveFrom(out);
    for (int k = 0; k < 5; ++k) {
      mrpt::obs::CActionCollection acts;
      mrpt::obs::CActionRobotMovement2D move;
      move.computeFromOdometry(mrpt::poses::CPose2D(0.1, 0, 0.01), {});
      acts.insert(move);
      arch << acts;
      mrpt::obs::CSensoryFrame sf;
      auto scan = std::make_shared<mrpt::obs::CObservation2DRangeScan>();
      scan->timestamp = mrpt::Clock::fromDouble(1.7e9 + k);
      scan->resizeScan(181);
      sf.insert(scan);
      auto imu = std::make_shared<mrpt::obs::CObservationIMU>();  // accelerometer only: unusable
      imu->timestamp = mrpt::Clock::fromDouble(1.7e9 + k);
      imu->set(mrpt::obs::IMU_X_ACC, 0.1);
      sf.insert(imu);
      arch << sf;
    }
  }
  io::RawlogReader r(p);
  int n = 0;
  while (r.next()) ++n;
  EXPECT_EQ(n, 0);
  const auto unused = r.unused();
  EXPECT_EQ(unused.at("mrpt::obs::CActionCollection"), 5);
  EXPECT_EQ(unused.at("mrpt::obs::CObservation2DRangeScan"), 5);
  EXPECT_EQ(unused.at("mrpt::obs::CObservationIMU without usable content"), 5);
  EXPECT_TRUE(r.damage().empty());
  fs::remove(p);
}
