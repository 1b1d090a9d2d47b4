// Bad input end to end: damaged files keep their good part and exit "partial" (3); configs and
// command-line values are refused before anything runs.
#include <gtest/gtest.h>
#include <rosbag/bag.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/PointCloud2.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/simulator/simulator.hpp"
#include "process.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
namespace fs = std::filesystem;

namespace {

const std::string kConfig = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";

std::string gcslamRun(const fs::path& input, const fs::path& out) {
  return bin("gcslam") + " run --no-progress --modules odometry --config " + kConfig + " --input " + input.string() +
         " --out " + out.string();
}

/// The partial run's odometry is the full run's, pose for pose, up to where the damage began.
void expectPrefixOf(const std::vector<StampedPose>& partial, const std::vector<StampedPose>& full, size_t min_poses) {
  ASSERT_GE(partial.size(), min_poses);
  ASSERT_LT(partial.size(), full.size());
  for (size_t i = 0; i + 1 < partial.size(); ++i) {
    EXPECT_EQ(partial[i].utime, full[i].utime);
    EXPECT_LT((partial[i].T.translation() - full[i].T.translation()).norm(), 1e-6) << i;
  }
}

}  // namespace

TEST(Hardening, TruncatedRawlogAndLcmLogGiveTheTrajectoryOfTheirGoodPart) {
  const fs::path dir = freshDir("truncated");
  const fs::path rawlog = dir / "demo.rawlog";
  auto r = runCmd(bin("gcslam") + " sim demo --duration 12 --no-progress -o " + rawlog.string());
  ASSERT_EQ(r.code, 0) << r.output;
  // The full run, recording its input channels into an LCM log on the way.
  r = runCmd(gcslamRun(rawlog, dir / "full") + " --record " + (dir / "in.lcmlog").string() +
             " --record-channels 'GCSLAM_(LIDAR|IMU|GPS|WHEEL)'");
  ASSERT_EQ(r.code, 0) << r.output;
  const auto full = readTum(dir / "full/trajectory.tum");
  ASSERT_GE(full.size(), 100u);

  for (const std::string name : {"demo.rawlog", "in.lcmlog"}) {
    const std::string all = readFile(dir / name);
    const fs::path cut = dir / ("cut_" + name);
    writeFileAtomic(cut, all.substr(0, all.size() * 6 / 10));
    r = runCmd(gcslamRun(cut, dir / ("out_" + name)));
    EXPECT_EQ(r.code, 3) << name << ": " << r.output;
    EXPECT_NE(r.output.find("input damaged: " + cut.string()), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("truncated"), std::string::npos) << r.output;
    const auto st = nlohmann::json::parse(readFile(dir / ("out_" + name) / "status.json"));
    EXPECT_FALSE(st["input"]["complete"].get<bool>());
    expectPrefixOf(readTum(dir / ("out_" + name) / "trajectory.tum"), full, 50);
  }
}

TEST(Hardening, AConfigWithAnErrorOnItsLastLineIsRefusedAndNothingRuns) {
  const fs::path dir = freshDir("config");
  const fs::path cfg = dir / "bad.yaml";
  writeFileAtomic(cfg, readFile(kConfig) + "zz_last_line: {voxel_m: 0.1\n");
  const auto r = runCmd(bin("gcslam") + " run --no-progress --config " + cfg.string() +
                        " --input 'sim:demo?duration=3' --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(cfg.string() + ":"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("YAML syntax error"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(Hardening, SimulationDurationsAreChecked) {
  // Defect: --duration 0, negative, NaN or 1e12 silently simulated the default route.
  const fs::path dir = freshDir("duration");
  for (const std::string d : {"0", "-3", "nan", "1e12"}) {
    const auto r = runCmd(bin("gcslam") + " sim demo --no-progress --duration " + d + " -o " + (dir / "x.rawlog").string());
    EXPECT_NE(r.code, 0) << d;
    EXPECT_NE(r.output.find("duration"), std::string::npos) << d << ": " << r.output;
    EXPECT_FALSE(fs::exists(dir / "x.rawlog")) << d;
  }
  const auto r = runCmd(bin("gcslam") + " run --no-progress --config " + kConfig +
                        " --input 'sim:demo?duration=-1' --out " + (dir / "o").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("duration must be a positive number"), std::string::npos) << r.output;
}

TEST(Hardening, AZeroQuaternionExtrinsicIsRefused) {
  const fs::path dir = freshDir("extrinsic");
  for (const std::string t : {"0 0 0 0 0 0 0", "0 0 0 nan 0 0 1", "0 0 0 2 0 0 0"}) {
    const auto r = runCmd(bin("gcslam") + " import rosbag /nonexistent.bag -o " + (dir / "x.rawlog").string() +
                          " --lidar /p --imu /i --T-body-lidar '" + t + "'");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.output.find("--T-body-lidar"), std::string::npos) << t << ": " << r.output;
  }
}

namespace {

sensor_msgs::PointCloud2 toCloud(const LidarScan& s) {
  sensor_msgs::PointCloud2 pc;
  pc.header.stamp.fromNSec(static_cast<uint64_t>(s.utime) * 1000);
  pc.header.frame_id = "velodyne";
  pc.height = 1;
  pc.width = static_cast<uint32_t>(s.points.size());
  const char* names[] = {"x", "y", "z", "intensity"};
  for (uint32_t i = 0; i < 4; ++i) {
    sensor_msgs::PointField f;
    f.name = names[i];
    f.offset = 4 * i;
    f.datatype = sensor_msgs::PointField::FLOAT32;
    f.count = 1;
    pc.fields.push_back(f);
  }
  sensor_msgs::PointField ring, time;
  ring.name = "ring", ring.offset = 16, ring.datatype = sensor_msgs::PointField::UINT16, ring.count = 1;
  time.name = "time", time.offset = 18, time.datatype = sensor_msgs::PointField::FLOAT32, time.count = 1;
  pc.fields.push_back(ring);
  pc.fields.push_back(time);
  pc.point_step = 22;
  pc.row_step = pc.point_step * pc.width;
  pc.data.resize(pc.row_step);
  for (size_t i = 0; i < s.points.size(); ++i) {
    const auto& p = s.points[i];
    const float xyzi[4] = {p.x, p.y, p.z, p.intensity};
    const uint16_t r = static_cast<uint16_t>(p.ring);
    uint8_t* d = pc.data.data() + i * pc.point_step;
    std::memcpy(d, xyzi, 16);
    std::memcpy(d + 16, &r, 2);
    std::memcpy(d + 18, &p.t, 4);
  }
  return pc;
}

/// The simulator's demo as a Velodyne driver's bag would hold it; returns the LiDAR extrinsic.
std::string writeDemoBag(const fs::path& bag_path, double duration_s) {
  auto p = sim::ScenarioParams::fromYaml(config::Config().section("simulator"), "demo");
  p.duration_s = duration_s;
  sim::Simulator sim(p);
  rosbag::Bag bag(bag_path.string(), rosbag::bagmode::Write);
  std::string extrinsic;
  while (auto e = sim.next()) {
    const ros::Time t = ros::Time().fromNSec(static_cast<uint64_t>(eventUtime(*e)) * 1000);
    if (const auto* s = std::get_if<LidarScan>(&*e)) {
      bag.write("/points", t, toCloud(*s));
      if (extrinsic.empty()) {
        const Eigen::Quaterniond q(s->T_body_lidar.linear());
        const Eigen::Vector3d x = s->T_body_lidar.translation();
        char b[200];
        std::snprintf(b, sizeof b, "%.9f %.9f %.9f %.12f %.12f %.12f %.12f", x.x(), x.y(), x.z(), q.w(), q.x(), q.y(), q.z());
        extrinsic = b;
      }
    } else if (const auto* i = std::get_if<ImuSample>(&*e)) {
      sensor_msgs::Imu m;
      m.header.stamp = t;
      m.orientation_covariance[0] = -1;  // no orientation
      m.angular_velocity.x = i->angular_velocity.x(), m.angular_velocity.y = i->angular_velocity.y();
      m.angular_velocity.z = i->angular_velocity.z();
      m.linear_acceleration.x = i->specific_force.x(), m.linear_acceleration.y = i->specific_force.y();
      m.linear_acceleration.z = i->specific_force.z();
      bag.write("/imu", t, m);
    }
  }
  return extrinsic;
}

}  // namespace

TEST(Hardening, ATruncatedBagGivesTheTrajectoryOfItsGoodPart) {
  // rosbag cannot open a bag without its index (written last): a bag cut short is read record
  // by record up to the cut, and the import ends "partial".
  const fs::path dir = freshDir("bag");
  const fs::path bag = dir / "demo.bag";
  const std::string extrinsic = writeDemoBag(bag, 12);
  const std::string topics = " --lidar /points --imu /imu --T-body-lidar '" + extrinsic + "' --no-progress";
  auto r = runCmd(bin("gcslam") + " import rosbag " + bag.string() + " -o " + (dir / "full.rawlog").string() + topics);
  ASSERT_EQ(r.code, 0) << r.output;
  r = runCmd(gcslamRun(dir / "full.rawlog", dir / "full"));
  ASSERT_EQ(r.code, 0) << r.output;
  const auto full = readTum(dir / "full/trajectory.tum");
  ASSERT_GE(full.size(), 100u);

  const std::string all = readFile(bag);
  const fs::path cut = dir / "cut.bag";
  writeFileAtomic(cut, all.substr(0, all.size() * 6 / 10));
  r = runCmd(bin("gcslam") + " import rosbag " + cut.string() + " -o " + (dir / "cut.rawlog").string() + topics);
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("input damaged: " + cut.string()), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("every message before it was read"), std::string::npos) << r.output;
  r = runCmd(gcslamRun(dir / "cut.rawlog", dir / "cut"));
  ASSERT_EQ(r.code, 0) << r.output;  // the rawlog written from the good part is whole
  expectPrefixOf(readTum(dir / "cut/trajectory.tum"), full, 50);
}

TEST(Hardening, AMetricThatOverflowsIsAnErrorNamingTheFile) {
  // Defect: an estimate scaled by 1e300 printed inf metrics and exited 0.
  const fs::path dir = freshDir("overflow");
  std::vector<StampedPose> gt, est;
  for (int i = 0; i < 50; ++i) {
    StampedPose p;
    p.utime = 1'000'000 + 100'000 * i;
    p.T.translation() = Eigen::Vector3d(0.5 * i, 0.1 * i, 0);
    gt.push_back(p);
    p.T.translation() *= 1e300;
    est.push_back(p);
  }
  writeTum(dir / "gt.tum", gt);
  writeTum(dir / "huge.tum", est);
  const auto r = runCmd(bin("gcslam") + " eval --gt " + (dir / "gt.tum").string() + " --est " + (dir / "huge.tum").string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("huge.tum"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("not finite"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("inf"), std::string::npos) << "no infinite figure printed: " << r.output;
}

TEST(Hardening, EveryExecutableExitsOneOnABadArgument) {
  // Defect: CLI11's own codes (105 for a value out of range) instead of the documented 1.
  const fs::path dir = freshDir("exit_codes");
  const std::string cfg = " --config " + kConfig;
  for (const std::string& cmd :
       {bin("gcslam") + " sim demo --seed -4 -o " + (dir / "x.rawlog").string(),
        bin("gcslam") + " run" + cfg + " --input sim:demo --out " + (dir / "o").string() + " --no-such-option",
        bin("gcslam-odometry") + " --config " + (dir / "missing.yaml").string(),
        bin("gcslam-player") + " sim:demo --speed",
        bin("gcslam-driver-gps") + cfg + " --bogus 1", bin("gcslam-view") + " --port 70000"}) {
    const auto r = runCmd(cmd);
    EXPECT_EQ(r.code, 1) << cmd << "\n" << r.output;
  }
  EXPECT_EQ(runCmd(bin("gcslam") + " --help").code, 0);
}

TEST(Hardening, MapOptionsOutOfRangeAreRefusedNamingTheOption) {
  // Defect: gcslam map --resolution -1 silently used the run's resolution.
  const fs::path dir = freshDir("map_options");
  const auto run = runCmd(bin("gcslam") + " run --no-progress --config " + kConfig +
                          " --input 'sim:demo?duration=8' --out " + (dir / "run").string());
  ASSERT_EQ(run.code, 0) << run.output;
  for (const std::string bad : {"--resolution -1", "--resolution 0", "--voxel 1e9"}) {
    const auto r = runCmd(bin("gcslam") + " map --run " + (dir / "run").string() + " --out " +
                          (dir / "x.bt").string() + " " + bad);
    EXPECT_EQ(r.code, 1) << bad << ": " << r.output;
    EXPECT_NE(r.output.find(bad.substr(0, bad.find(' '))), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "x.bt"));
  }
  EXPECT_EQ(runCmd(bin("gcslam") + " map --run " + (dir / "run").string() + " --out " + (dir / "x.bt").string() +
                   " --resolution 0.5").code, 0);
}

TEST(Hardening, CtrlCOnALongRunWritesTheOutputsOfWhatWasRead) {
  // Defect: Ctrl-C on gcslam run ended it with nothing written. Now the first SIGINT stops the
  // input, the stack finishes what is in flight and every output is written; exit 3 (partial).
  const fs::path dir = freshDir("ctrl_c");
  // SIGINT once the run's store holds 25 keyframes (at most 5 minutes): a fixed delay raced with
  // a slow start, and a fixed time counted fewer keyframes on a loaded machine.
  const std::string out = (dir / "out").string();
  const auto r = runCmd("sh -c '" + bin("gcslam") + " run --no-progress --config " + kConfig + " --input sim:park --out " +
                        out + " & p=$!; i=0; while [ $(ls " + out + "/keyframes 2>/dev/null | grep -c bin) -lt 25 ] && " +
                        "[ $i -lt 3000 ]; do sleep 0.1; i=$((i+1)); done; kill -INT $p; wait $p'");
  ASSERT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("stopped by SIGINT"), std::string::npos) << r.output;
  const auto st = nlohmann::json::parse(readFile(dir / "out/status.json"));
  EXPECT_FALSE(st["complete"].get<bool>());
  EXPECT_NE(st["stopped"].get<std::string>().find("SIGINT"), std::string::npos);
  const auto trajectory = readTum(dir / "out/trajectory.tum");
  EXPECT_GE(trajectory.size(), 25u) << "every keyframe stored before the stop is in the trajectory";
  for (const char* f : {"odometry.tum", "map.pcd", "map.bt", "metrics.json"})
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  // The metrics are of the part that was read: the ground truth is cut to the trajectory's span.
  const auto metrics = nlohmann::json::parse(readFile(dir / "out/metrics.json"));
  EXPECT_LT(metrics["ate"]["rmse"].get<double>(), 1.0) << metrics.dump();
}
