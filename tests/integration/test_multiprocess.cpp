// The multi-process mode over udpm://, inside a private network namespace (DESIGN.md: multicast
// never on the host network): gcslam launch starts gcslam-player and lcm-logger, and the
// recorded log must hold every message of the rawlog.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include <map>

#include <nlohmann/json.hpp>

#include "gcslam/common/fs.hpp"
#include "gcslam/io/rawlog.hpp"
#include "lcm_logs.hpp"
#include "process.hpp"
#include "synthetic_rawlog.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
namespace fs = std::filesystem;

namespace {

const std::string kConfig = std::string(GCSLAM_SOURCE_DIR) + "/configs/kitti.yaml";

bool haveNetns() {
  static const bool ok =
      runCmd("unshare --net sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo'").code == 0;
  return ok;
}

std::string inNetns(const std::string& cmd) {
  return "unshare --net sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && " + cmd +
         "'";
}

fs::path writeRawlog(const fs::path& dir, int scans, int points) {
  SyntheticLog o;
  o.scans = scans;
  o.points_per_scan = points;
  o.imu_per_gps = 50;
  o.fix = FixType::Single;
  o.gps_variance_m2 = 1.0;
  return writeSyntheticRawlog(dir / "mp.rawlog", o);
}

/// The processes a launch started (launch.json) that still exist: none may outlive it.
std::vector<std::string> survivors(const fs::path& run_dir) {
  std::vector<std::string> alive;
  const auto manifest = nlohmann::json::parse(readFile(run_dir / "launch.json"));
  for (const auto& p : manifest["processes"]) {
    const int pid = p["pid"].get<int>();
    EXPECT_GT(pid, 0) << p.dump();
    if (fs::exists("/proc/" + std::to_string(pid))) alive.push_back(p["name"].get<std::string>());
  }
  return alive;
}

}  // namespace

TEST(MultiProcess, PlayerToLoggerKeepsEveryMessage) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace (needs root or "
                                    "user namespaces); multicast is never used on the host";
  const fs::path dir = freshDir("multiprocess");
  // 30k-point clouds: 630 kB each, the size the default socket buffer silently drops.
  const fs::path rawlog = writeRawlog(dir, 20, 30000);
  const auto r = runCmd(inNetns(bin("gcslam") + " launch --config " + kConfig + " --input " +
                                rawlog.string() + " --record --run-name mp --logs-dir " +
                                dir.string() + " --speed 1 --linger 1"));
  ASSERT_EQ(r.code, 0) << r.output;
  const auto counts = channelCounts(dir / "mp/run.lcmlog");
  EXPECT_EQ(counts.count("GCSLAM_LIDAR") ? counts.at("GCSLAM_LIDAR") : 0, 20);
  EXPECT_EQ(counts.count("GCSLAM_IMU") ? counts.at("GCSLAM_IMU") : 0, 200);
  EXPECT_EQ(counts.count("GCSLAM_GPS") ? counts.at("GCSLAM_GPS") : 0, 4);
  EXPECT_TRUE(fs::exists(dir / "mp/player.log"));
  EXPECT_TRUE(fs::exists(dir / "mp/config_used.yaml"));
  // Every process (logger, odometry, gravity, scancontext, graph, mapping, player) ended when the launch did, each
  // cleanly: the launch says why it stopped, each module that it stopped after its input.
  EXPECT_NE(r.output.find("stopped (source finished)"), std::string::npos) << r.output;
  const auto manifest = nlohmann::json::parse(readFile(dir / "mp/launch.json"));
  EXPECT_EQ(manifest["processes"].size(), 7u) << manifest.dump();
  for (const char* m : {"gravity", "scancontext", "graph", "mapping"})
    EXPECT_NE(readFile(dir / "mp" / (std::string(m) + ".log")).find(std::string(m) + ": stopped: "), std::string::npos) << m;
  EXPECT_TRUE(survivors(dir / "mp").empty());
  const std::string odometry_log = readFile(dir / "mp/odometry.log");
  // It subscribes to the scans and the IMU (and wheels, absent here): 20 + 200 messages.
  EXPECT_NE(odometry_log.find("odometry: stopped: 220 messages in"), std::string::npos) << odometry_log;
  // Per-process resources from /proc.
  const std::string res = readFile(dir / "mp/resources.json");
  EXPECT_NE(res.find("\"player\""), std::string::npos) << res;
  EXPECT_NE(res.find("\"lcm-logger\""), std::string::npos) << res;
  EXPECT_NE(res.find("peak_rss_mib"), std::string::npos) << res;

  // The recorded LCM log replays into `gcslam run` with the same content.
  const auto run = runCmd(bin("gcslam") + " run --no-progress --config " + kConfig + " --input " +
                          (dir / "mp/run.lcmlog").string() + " --out " + (dir / "replay").string());
  ASSERT_EQ(run.code, 0) << run.output;
  EXPECT_NE(run.output.find("224 input messages, 20 scans"), std::string::npos) << run.output;
}

TEST(MultiProcess, CtrlCStopsEveryProcessCleanly) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace";
  const fs::path dir = freshDir("ctrlc");
  const fs::path rawlog = writeRawlog(dir, 100, 1000);  // 10 s of data in real time
  const std::string launch = bin("gcslam") + " launch --config " + kConfig + " --input " +
                             rawlog.string() + " --record --run-name c --logs-dir " +
                             dir.string() + " --speed 1";
  // Interrupted once the logger has written something (seven processes start first; on a
  // loaded machine that took longer than a fixed 2 s), with most of the 10 s still to come.
  const std::string log = (dir / "c/run.lcmlog").string();
  const auto r = runCmd(inNetns(launch + " & pid=$!; for i in $(seq 150); do [ -s " + log +
                                " ] && break; sleep 0.2; done; sleep 1; kill -INT $pid; wait $pid; "
                                "echo launch_rc=$?"));
  EXPECT_NE(r.output.find("launch_rc=0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stopped (interrupted)"), std::string::npos) << r.output;
  // Nothing the launch started outlives it, and none had to be killed.
  EXPECT_TRUE(survivors(dir / "c").empty());
  EXPECT_EQ(r.output.find("killed"), std::string::npos) << r.output;
  EXPECT_NE(readFile(dir / "c/odometry.log").find("odometry: stopped: "), std::string::npos);
  const auto counts = channelCounts(dir / "c/run.lcmlog");
  ASSERT_TRUE(counts.count("GCSLAM_IMU")) << "the logger recorded until the stop";
  EXPECT_LT(counts.at("GCSLAM_IMU"), 1000) << "stopped before the end of the input";
}
