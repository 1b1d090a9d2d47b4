// A ROS 2 bag as the input of the whole stack (issue 29): the demo written as an MCAP and an
// sqlite3 bag, listed, imported and run directly; the trajectory is the rawlog's.
#include <gtest/gtest.h>

#include <fstream>

#include "gcslam/common/fs.hpp"
#include "gcslam/io/rawlog.hpp"
#include "live_support.hpp"
#include "process.hpp"
#include "ros2_bag_writer.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
using namespace gcslam::testdata::live;
namespace fs = std::filesystem;

TEST(Ros2BagInput, TheDemoFromARos2BagGivesTheTrajectoryOfItsRawlog) {
  const fs::path dir = freshDir("ros2_input");
  const std::string gcslam = bin("gcslam");
  const fs::path rawlog = dir / "demo.rawlog";
  ASSERT_EQ(runCmd(gcslam + " sim demo --no-progress --duration 25 -o " + rawlog.string()).code, 0);
  std::vector<SensorEvent> events;
  {
    io::RawlogReader in(rawlog);
    while (auto e = in.next()) events.push_back(std::move(*e));
  }
  Ros2BagOptions mcap;
  Ros2BagOptions sqlite;
  sqlite.storage = Ros2BagOptions::Storage::Sqlite;
  writeRos2Bag(dir / "mcap_bag", events, mcap);
  writeRos2Bag(dir / "sqlite_bag", events, sqlite);

  const auto listed = runCmd(gcslam + " import rosbag " + (dir / "mcap_bag").string() + " --list");
  EXPECT_EQ(listed.code, 0) << listed.output;
  for (const char* t : {"/points", "sensor_msgs/msg/PointCloud2", "/imu", "sensor_msgs/msg/Imu", "total"})
    EXPECT_NE(listed.output.find(t), std::string::npos) << t << "\n" << listed.output;
  // A topic that is not there: named, with the bag's topics.
  const auto wrong = runCmd(gcslam + " import rosbag " + (dir / "sqlite_bag").string() + " --lidar /velodyne -o " +
                            (dir / "x.rawlog").string());
  EXPECT_EQ(wrong.code, 1) << wrong.output;
  EXPECT_NE(wrong.output.find("has no topic /velodyne; its topics are:"), std::string::npos) << wrong.output;

  // The simulator's LiDAR mount, which a rawlog's scans carry and a bag does not (its /tf).
  const std::string mount = " --set \"runtime.bag_T_body_lidar=0 0 0.3 1 0 0 0\"";
  const auto run = [&](const fs::path& input, const std::string& name) {
    const auto r = runCmd(gcslam + " run --no-progress --config " + (fs::path(GCSLAM_SOURCE_DIR) / "configs/sim_demo.yaml").string() +
                          " --input " + input.string() + mount + " --out " + (dir / name).string());
    EXPECT_EQ(r.code, 0) << r.output;
    return dir / name / "trajectory.tum";
  };
  const fs::path reference = run(rawlog, "from_rawlog");
  ASSERT_TRUE(fs::exists(reference));
  // Read directly, streamed: within a millimetre of the rawlog's trajectory (measured 0.2 mm
  // rmse: not bit for bit, docs/BENCHMARKS.md "ROS 2 bags" says why), and the two storage
  // formats give the same trajectory, byte for byte.
  const fs::path from_mcap = run(dir / "mcap_bag", "from_mcap");
  EXPECT_LT(ate(reference, from_mcap, dir / "mcap.json"), 0.001);
  EXPECT_EQ(readFile(run(dir / "sqlite_bag" / "metadata.yaml", "from_sqlite")), readFile(from_mcap));
  // Imported first, the same as read directly.
  const auto imported = runCmd(gcslam + " import rosbag " + (dir / "mcap_bag").string() +
                               " --T-body-lidar \"0 0 0.3 1 0 0 0\" --no-progress -o " + (dir / "imported.rawlog").string());
  EXPECT_EQ(imported.code, 0) << imported.output;
  EXPECT_EQ(readFile(run(dir / "imported.rawlog", "from_import")), readFile(from_mcap));
  // A bag cut short (the recorder's disk full): imported to its last intact chunk, the cut
  // named, exit code 3 (partial).
  const fs::path cut = dir / "cut_bag";
  fs::create_directories(cut);
  fs::copy_file(dir / "mcap_bag" / "metadata.yaml", cut / "metadata.yaml");
  const std::string name = "mcap_bag_0.mcap";
  const std::string whole = readFile(dir / "mcap_bag" / name);
  std::ofstream(cut / name, std::ios::binary) << whole.substr(0, whole.size() / 2);
  const auto partial = runCmd(gcslam + " import rosbag " + cut.string() + " --no-progress -o " + (dir / "cut.rawlog").string());
  EXPECT_EQ(partial.code, 3) << partial.output;
  EXPECT_NE(partial.output.find(name + ", byte "), std::string::npos) << partial.output;
  EXPECT_NE(partial.output.find("cut short"), std::string::npos) << partial.output;
}
