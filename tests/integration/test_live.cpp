// Live operation of the multi-process stack (gcslam launch), each test inside private network
// namespaces (DESIGN.md: multicast never on the host network): a crashed module is restarted
// and the run completes; Ctrl-C mid-run leaves complete, readable outputs; a session recorded
// with lcm-logger and replayed with lcm-logplayer at 1x gives gcslam run's trajectory; the stack
// split over two network namespaces joined by a veth pair reaches the same result.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>
#include <thread>

#include "gcslam/common/fs.hpp"
#include "gcslam/status2_t.hpp"
#include "lcm_logs.hpp"
#include "live_support.hpp"
#include "process.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
using namespace gcslam::testdata::live;
namespace fs = std::filesystem;

namespace {

/// Every status report of `module` in an LCM log.
std::vector<gcslam::status2_t> statuses(const fs::path& log, const std::string& module) {
  std::vector<gcslam::status2_t> out;
  ::lcm::LogFile f(log.string(), "r");
  if (!f.good()) return out;
  while (const ::lcm::LogEvent* e = f.readNextEvent()) {
    if (e->channel != "GCSLAM_STATUS") continue;
    gcslam::status2_t m;
    if (m.decode(e->data, 0, e->datalen) >= 0 && m.module == module) out.push_back(m);
  }
  return out;
}

double value(const gcslam::status2_t& m, const std::string& name) {
  for (int i = 0; i < m.num_values; ++i)
    if (m.names[i] == name) return m.values[i];
  return NAN;
}

/// The trajectory the multi-process stack published (its last GCSLAM_PATH), from a launch's
/// recording: gcslam run without modules replays the modules' channels.
fs::path launchTrajectory(const fs::path& run_log, const fs::path& out) {
  const auto r = runCmd(gcslamExe() + " run --no-progress --config " + kConfig + " --modules '' --input " +
                        run_log.string() + " --out " + out.string());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("from path"), std::string::npos) << r.output;
  return out / "trajectory.tum";
}

/// The sensors of `seconds` of the demo scenario, published by gcslam-player in real time and
/// recorded with lcm-logger (a launch without modules).
fs::path recordSensors(const fs::path& dir, double seconds) {
  const auto r = runCmd(inNetns(gcslamExe() + " launch --config " + kConfig + " --modules \"\" --input " +
                                "\"sim:demo?duration=" + std::to_string(seconds) + "\" --record --run-name sensors --logs-dir " +
                                dir.string() + " --linger 1"));
  EXPECT_EQ(r.code, 0) << r.output;
  return dir / "sensors/run.lcmlog";
}

}  // namespace

TEST(Live, CrashedModuleIsRestartedAndTheRunCompletes) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace (needs root or user namespaces)";
  const fs::path dir = freshDir("live_restart");
  const fs::path run = dir / "r";
  Background launch(inNetns(gcslamExe() + " launch --config " + kConfig +
                            " --input \"sim:demo?duration=12\" --record --run-name r --logs-dir " + dir.string()));
  ASSERT_TRUE(waitUntilRecording(run, 3.0));
  const int pid = processPid(run, "gravity");
  ASSERT_GT(pid, 0);
  ASSERT_EQ(::kill(pid, SIGKILL), 0);  // a crash: no chance to clean up
  const auto r = launch.wait();
  // The launch restarted it, the input played to its end, every process stopped cleanly.
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("gravity stopped unexpectedly (signal Killed)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("restarted gravity"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stopped (source finished), 1 restart;"), std::string::npos) << r.output;
  const auto manifest = nlohmann::json::parse(readFile(run / "launch.json"));
  for (const auto& p : manifest["processes"]) {
    EXPECT_EQ(p["restarts"].get<int>(), p["name"] == "gravity" ? 1 : 0) << p.dump();
    EXPECT_FALSE(fs::exists("/proc/" + std::to_string(p["pid"].get<int>()))) << p["name"];
  }
  EXPECT_NE(processPid(run, "gravity"), pid) << "launch.json names the new process";
  // Its log kept what the first one printed, then the second's start and clean stop.
  const std::string log = readFile(run / "gravity.log");
  EXPECT_NE(log.find("running on"), log.rfind("running on")) << log;
  EXPECT_NE(log.find("gravity: stopped: "), std::string::npos) << log;
  // The restart is on GCSLAM_STATUS: the launcher's reports count it.
  const auto st = statuses(run / "run.lcmlog", "launch");
  ASSERT_FALSE(st.empty());
  EXPECT_EQ(value(st.back(), "restarts gravity"), 1.0);
  EXPECT_EQ(value(st.back(), "restarts"), 1.0);
  // The restarted gravity extractor published again: gravity estimates after the crash.
  EXPECT_GT(channelCounts(run / "run.lcmlog")["GCSLAM_GRAVITY"], 0);
}

TEST(Live, ProcessThatKeepsCrashingFailsTheLaunch) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace";
  const fs::path dir = freshDir("live_crashloop");
  // A config the module refuses at start: it exits 1 at every start.
  const auto r = runCmd(inNetns(gcslamExe() + " launch --config " + kConfig + " --modules gravity --set gravity.min_window_s=-1" +
                                " --input \"sim:demo?duration=30\" --max-restarts 2 --run-name c --logs-dir " + dir.string()));
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("restarting gravity in 0.5 s (restart 1 of at most 2 in a row)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("restarting gravity in 1 s (restart 2 of at most 2 in a row)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stopped (gravity failed 3 times)"), std::string::npos) << r.output;
}

TEST(Live, InterruptMidRunLeavesCompleteReadableOutputs) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace";
  const fs::path dir = freshDir("live_sigint");
  const fs::path run = dir / "i";
  Background launch(inNetns(gcslamExe() + " launch --config " + kConfig + " --input \"sim:demo?duration=50\"" +
                            " --record --run-name i --logs-dir " + dir.string() + " & pid=$!; echo $pid > " +
                            (dir / "launch.pid").string() + "; wait $pid; echo launch_rc=$?"));
  ASSERT_TRUE(waitUntilRecording(run, 12.0));
  const int pid = std::stoi(readFile(dir / "launch.pid"));
  ASSERT_EQ(::kill(pid, SIGINT), 0) << "pid " << pid << ": " << std::strerror(errno);
  const auto r = launch.wait();
  EXPECT_NE(r.output.find("launch_rc=0"), std::string::npos) << r.output;
  // Sources first, then a drain, then the modules, the logger last.
  const size_t drain = r.output.find("sources stopped; modules drain");
  EXPECT_NE(drain, std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("killed"), std::string::npos) << r.output;
  // The maps are there and whole: the keyframe store re-exports, and the recording (closed
  // last, with the modules' final status) replays into the trajectory the graph published.
  for (const char* f : {"map.pcd", "map.bt", "keyframes/poses.csv", "run.lcmlog"})
    EXPECT_GT(fs::file_size(run / f), 0u) << f;
  for (const auto& e : fs::directory_iterator(run))
    EXPECT_EQ(e.path().extension(), e.path().extension() == ".tmp" ? ".none" : e.path().extension().string())
        << "a temporary file was left: " << e.path();
  const auto m = runCmd(gcslamExe() + " map --run " + run.string() + " --out " + (dir / "again.pcd").string());
  EXPECT_EQ(m.code, 0) << m.output;
  const fs::path traj = launchTrajectory(run / "run.lcmlog", dir / "traj");
  EXPECT_GT(readFile(traj).size(), 0u);
  for (const char* module : {"odometry", "graph", "mapping"})
    EXPECT_FALSE(statuses(run / "run.lcmlog", module).empty()) << module;
  const auto counts = channelCounts(run / "run.lcmlog");
  EXPECT_LT(counts.at("GCSLAM_LIDAR"), 400) << "stopped well before the end of the 50 s input";
}

TEST(Live, FedFasterThanItCanGoTheOdometryCatchesUpAndTheMappingStillMapsEveryKeyframe) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace";
  const fs::path dir = freshDir("live_overload");
  const fs::path run = dir / "o";
  // --speed 0: the player publishes as fast as the simulator makes the scans, far faster than
  // the odometry matches them on any machine.
  const auto r = runCmd(inNetns(gcslamExe() + " launch --config " + kConfig + " --input \"sim:demo?duration=20\"" +
                                " --speed 0 --record --run-name o --logs-dir " + dir.string() + " --linger 1"));
  ASSERT_EQ(r.code, 0) << r.output;
  const auto counts = channelCounts(run / "run.lcmlog");
  const auto odometry = statuses(run / "run.lcmlog", "odometry");
  ASSERT_FALSE(odometry.empty());
  // It went on with the newest scans, skipping late ones, and said so: how many, and that it
  // fell beyond the limit (0.3 s) before it skipped.
  const double skipped = value(odometry.back(), "late_skipped");
  EXPECT_GT(skipped, 0) << "fed at full speed, the odometry skipped nothing";
  EXPECT_LT(skipped, counts.at("GCSLAM_LIDAR")) << "it handled some scans";
  EXPECT_GT(value(odometry.back(), "behind_max_s"), 0.3);
  EXPECT_GT(counts.at("GCSLAM_ODOMETRY"), 0);
  EXPECT_LE(counts.at("GCSLAM_ODOMETRY") + static_cast<int64_t>(skipped), counts.at("GCSLAM_LIDAR") + 2)
      << "a skipped scan has no pose";
  // The back-end ran at the lower priority and, however far behind, put every keyframe the
  // odometry published into its map before it stopped.
  const auto manifest = nlohmann::json::parse(readFile(run / "launch.json"));
  for (const auto& p : manifest["processes"])
    EXPECT_EQ(p["nice"].get<int>(), p["name"] == "mapping" || p["name"] == "scancontext" ? 5 : 0) << p.dump();
  const auto mapping = statuses(run / "run.lcmlog", "mapping");
  ASSERT_FALSE(mapping.empty());
  EXPECT_EQ(value(mapping.back(), "keyframes_missed"), 0);
  EXPECT_FALSE(std::isnan(value(mapping.back(), "behind_max_s")));
  // Its keyframes are 0, 1, ... with none missing, at least as many as the logger recorded
  // (which, at full speed, may itself lose one).
  std::istringstream poses(readFile(run / "keyframes/poses.csv"));
  std::string line;
  int64_t n = 0;
  while (std::getline(poses, line)) {
    if (line.empty() || line[0] == '#') continue;
    EXPECT_EQ(std::stoll(line.substr(0, line.find(','))), n) << line;
    ++n;
  }
  EXPECT_GE(n, counts.at("GCSLAM_KEYFRAME"));
  EXPECT_GT(n, 5);
}

TEST(Live, LoggedSessionReplayedAtRealTimeMatchesGcslamRun) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace";
  const fs::path dir = freshDir("live_equivalence");
  const fs::path sensors = recordSensors(dir, 25);
  const auto counts = channelCounts(sensors);
  ASSERT_GT(counts.count("GCSLAM_LIDAR") ? counts.at("GCSLAM_LIDAR") : 0, 240);
  // The offline reference: gcslam run on the recording.
  const auto ref = runCmd(gcslamExe() + " run --no-progress --config " + kConfig + " --input " + sensors.string() +
                          " --out " + (dir / "ref").string());
  ASSERT_EQ(ref.code, 0) << ref.output;
  // The multi-process stack fed by lcm-logplayer at 1x.
  const auto live = runCmd(inNetns(gcslamExe() + " launch --config " + kConfig + " --replay " + sensors.string() +
                                   " --speed 1 --record --run-name live --logs-dir " + dir.string()));
  ASSERT_EQ(live.code, 0) << live.output;
  const fs::path traj = launchTrajectory(dir / "live/run.lcmlog", dir / "live_traj");
  const double d = ate(dir / "ref/trajectory.tum", traj, dir / "ate.json");
  std::printf("multi-process replay vs gcslam run: ATE %.3g m\n", d);
  EXPECT_LT(d, 0.05);
}

TEST(Live, StackSplitOverTwoHostsReachesTheSameResult) {
  if (runCmd("ip netns add gcslam_probe && ip netns del gcslam_probe").code != 0)
    GTEST_SKIP() << "cannot create named network namespaces (needs root)";
  const fs::path dir = freshDir("live_two_hosts");
  const fs::path sensors = recordSensors(dir, 25);
  const auto ref = runCmd(gcslamExe() + " run --no-progress --config " + kConfig + " --input " + sensors.string() +
                          " --out " + (dir / "ref").string());
  ASSERT_EQ(ref.code, 0) << ref.output;
  const auto r = runCmd("sh " + std::string(GCSLAM_SOURCE_DIR) + "/tests/integration/two_hosts.sh " + bin("gcslam") + " " +
                        kConfig + " " + sensors.string() + " " + dir.string());
  ASSERT_EQ(r.code, 0) << r.output;
  // Host A ran the front-end, host B the back-end; the path came over the veth.
  EXPECT_NE(readFile(dir / "a/odometry.log").find("odometry: stopped: "), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "a/graph.log"));
  EXPECT_NE(readFile(dir / "b/graph.log").find("graph: stopped: "), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "b/odometry.log"));
  const fs::path traj = launchTrajectory(dir / "b/run.lcmlog", dir / "b_traj");
  const double d = ate(dir / "ref/trajectory.tum", traj, dir / "ate.json");
  std::printf("two hosts vs gcslam run: ATE %.3g m\n", d);
  EXPECT_LT(d, 0.05);
}

TEST(Live, SpyFindsEveryMessageClass) {
  // The class discovery lcm-spy runs at start, with the CLASSPATH gcslam spy gives it.
  const auto r = runCmd(gcslamExe() + " spy --list-types");
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* t : {"lidar_scan_t", "imu_t", "wheel_odom_t", "gps_fix_t", "odometry_t", "keyframe_t", "gravity_t",
                        "loop_t", "path_t", "pose_t", "octomap_t", "status_t", "status2_t", "map_match_t"})
    EXPECT_NE(r.output.find(std::string("class gcslam.") + t + "\n"), std::string::npos) << t << "\n" << r.output;
  const auto headless = runCmd("env -u DISPLAY -u WAYLAND_DISPLAY " + gcslamExe() + " spy --lcm-url udpm://239.255.76.67:7667?ttl=0");
  EXPECT_EQ(headless.code, 1);
  EXPECT_NE(headless.output.find("no display is set"), std::string::npos) << headless.output;
}
