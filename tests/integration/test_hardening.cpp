// Bad input end to end: damaged files keep their good part and exit "partial" (3); configs and
// command-line values are refused before anything runs.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/trajectory.hpp"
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
