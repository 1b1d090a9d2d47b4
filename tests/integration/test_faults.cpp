// gcslam launch under fire (issue 25, docs/DECISIONS.md 78), each test inside a private network
// namespace: modules killed with SIGKILL mid-run resume from their checkpoints and lose no
// keyframe; the whole launch killed at once carries on with --resume; a launch stopped at any
// moment leaves outputs consistent with the keyframes so far; a checkpoint of another session is
// refused, never used and never overwritten.
#include <gtest/gtest.h>
#include <signal.h>

#include <nlohmann/json.hpp>

#include <fstream>
#include <sstream>
#include <thread>

#include "gcslam/common/fs.hpp"
#include "live_support.hpp"
#include "process.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
using namespace gcslam::testdata::live;
namespace fs = std::filesystem;

namespace {

constexpr double kSeconds = 40;  ///< of sim:demo, played in real time

std::string demo(double seconds) { return "\"sim:demo?duration=" + std::to_string(seconds) + "\""; }

/// gcslam run on the same input: the truth (gt.tum) and the offline trajectory.
fs::path offlineRun(const fs::path& dir, double seconds) {
  const auto r = runCmd(gcslamExe() + " run --no-progress --config " + kConfig + " --input " + demo(seconds) +
                        " --out " + (dir / "offline").string());
  EXPECT_EQ(r.code, 0) << r.output;
  return dir / "offline";
}

std::string launchCmd(const fs::path& dir, const std::string& run, double seconds) {
  return inNetns(gcslamExe() + " launch --config " + kConfig + " --input " + demo(seconds) +
                 " --record --run-name " + run + " --logs-dir " + dir.string());
}

/// Keyframe ids of the mapping store's final poses (keyframes/poses.csv).
std::vector<int64_t> mapIds(const fs::path& run) {
  std::ifstream in(run / "keyframes/poses.csv");
  std::vector<int64_t> ids;
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#') ids.push_back(std::stoll(line.substr(0, line.find(','))));
  return ids;
}

size_t tumPoses(const fs::path& file) {
  std::ifstream in(file);
  size_t n = 0;
  std::string line;
  while (std::getline(in, line)) n += !line.empty() && line[0] != '#';
  return n;
}

/// Every keyframe the odometry made is in the map and in the final trajectory: ids 0..N-1, no
/// gap, and the launch's trajectory.tum (the graph's last path) holds N poses.
void expectNoKeyframeLost(const fs::path& run) {
  const auto ids = mapIds(run);
  ASSERT_FALSE(ids.empty()) << run;
  for (size_t i = 0; i < ids.size(); ++i) ASSERT_EQ(ids[i], static_cast<int64_t>(i)) << "keyframe missing in the map";
  EXPECT_EQ(tumPoses(run / "trajectory.tum"), ids.size()) << "the final trajectory lacks keyframes of the map";
}

void killAll(const fs::path& run, int signal) {
  const auto manifest = nlohmann::json::parse(readFile(run / "launch.json"));
  for (const auto& p : manifest["processes"]) ::kill(p["pid"].get<int>(), signal);
}

}  // namespace

TEST(Faults, EveryModuleKilledMidRunResumesAndNoKeyframeIsLost) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace (needs root or user namespaces)";
  const fs::path dir = freshDir("faults_kill");
  const fs::path offline = offlineRun(dir, kSeconds);
  ASSERT_EQ(runCmd(launchCmd(dir, "ref", kSeconds)).code, 0);
  const double ref_ate = ate(offline / "gt.tum", dir / "ref/trajectory.tum", dir / "ref_ate.json");

  // Each stateful module killed alone, then the graph and the mapping together, and the
  // odometry twice within a minute.
  Background launch(launchCmd(dir, "r", kSeconds));
  const fs::path run = dir / "r";
  ASSERT_TRUE(waitUntilRecording(run, 0.0));
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<std::pair<double, std::vector<std::string>>> kills = {
      {6, {"odometry"}}, {10, {"gravity"}}, {14, {"mapping"}}, {18, {"scancontext"}}, {23, {"graph", "mapping"}},
      {30, {"odometry"}}};
  for (const auto& [at, modules] : kills) {
    std::this_thread::sleep_until(t0 + std::chrono::milliseconds(static_cast<int>(at * 1000)));
    for (const auto& m : modules) {
      const int pid = processPid(run, m);
      ASSERT_GT(pid, 0) << m;
      ASSERT_EQ(::kill(pid, SIGKILL), 0) << m;
    }
  }
  const auto r = launch.wait();
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("stopped (source finished), 7 restarts;"), std::string::npos) << r.output;
  for (const std::string m : {"odometry", "gravity", "scancontext", "graph", "mapping"}) {
    const std::string log = readFile(run / (m + ".log"));
    EXPECT_NE(log.find(m + ": resumed from"), std::string::npos) << m << ":\n" << log;
  }
  const std::string odo = readFile(run / "odometry.log");
  EXPECT_NE(odo.find("continues in the same odometry frame"), std::string::npos) << odo;
  EXPECT_NE(odo.find("keyframe(s) since its checkpoint published again"), std::string::npos) << odo;

  expectNoKeyframeLost(run);
  const auto status = nlohmann::json::parse(readFile(run / "status.json"));
  EXPECT_TRUE(status["complete"].get<bool>()) << status.dump(2);
  EXPECT_EQ(status["launch"]["restarts"]["odometry"].get<int>(), 2);
  EXPECT_EQ(status["launch"]["restarts"]["mapping"].get<int>(), 2);
  // The mapping alone, the first time: the odometry published again what it missed.
  EXPECT_NE(odo.find("mapping resumed: "), std::string::npos) << odo;
  // Within twice the uninterrupted run's error against the truth (it is about 1 cm: plus 5 mm),
  // and within 5 cm of the uninterrupted trajectory. Without resume the odometry's restart
  // starts a new frame: metres.
  const double fault_ate = ate(offline / "gt.tum", run / "trajectory.tum", dir / "r_ate.json");
  EXPECT_LT(fault_ate, 2 * ref_ate + 0.005) << "uninterrupted " << ref_ate;
  EXPECT_LT(ate(dir / "ref/trajectory.tum", run / "trajectory.tum", dir / "between.json"), 0.05);
  // No checkpoint left behind by a launch that finished.
  EXPECT_FALSE(fs::exists(run / "checkpoint"));
}

TEST(Faults, WholeLaunchKilledAtOnceCarriesOnWithResume) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace";
  const fs::path dir = freshDir("faults_power_cut");
  const double seconds = 30;
  const fs::path offline = offlineRun(dir, seconds);
  const double ref_ate = ate(offline / "gt.tum", offline / "trajectory.tum", dir / "ref_ate.json");
  const fs::path run = dir / "r";
  // A power cut: every process at once, 15 s in. The shell of the namespace runs the launch in
  // the background and kills all of it, children first (a dead launcher would SIGTERM them).
  {
    Background launch(launchCmd(dir, "r", seconds));
    ASSERT_TRUE(waitUntilRecording(run, 14.0));
    const auto manifest = nlohmann::json::parse(readFile(run / "launch.json"));
    killAll(run, SIGKILL);
    ::kill(manifest["pid"].get<int>(), SIGKILL);
    launch.wait();
  }
  ASSERT_TRUE(fs::exists(run / "checkpoint/session"));
  // Without --resume (or --fresh) the folder is refused: its checkpoints are not overwritten.
  const auto refused = runCmd(launchCmd(dir, "r", seconds));
  EXPECT_EQ(refused.code, 1) << refused.output;
  EXPECT_NE(refused.output.find("--resume continues it, --fresh discards them"), std::string::npos) << refused.output;

  const auto r = runCmd(inNetns(gcslamExe() + " launch --resume " + run.string()));
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("resuming session"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("the player starts at utime"), std::string::npos) << r.output;
  for (const std::string m : {"odometry", "graph", "mapping", "scancontext"})
    EXPECT_NE(readFile(run / (m + ".log")).find(m + ": resumed from"), std::string::npos) << m;
  expectNoKeyframeLost(run);
  const auto status = nlohmann::json::parse(readFile(run / "status.json"));
  EXPECT_TRUE(status["complete"].get<bool>()) << status.dump(2);
  EXPECT_TRUE(status["launch"]["resumed"].get<bool>());
  const double resumed_ate = ate(offline / "gt.tum", run / "trajectory.tum", dir / "r_ate.json");
  EXPECT_LT(resumed_ate, 2 * ref_ate + 0.005) << "uninterrupted " << ref_ate;
  // The whole route: the resumed trajectory reaches the input's end.
  EXPECT_GE(tumPoses(run / "trajectory.tum") + 3, tumPoses(offline / "trajectory.tum"));
}

TEST(Faults, LaunchStoppedAtAnyMomentLeavesConsistentOutputs) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace";
  const fs::path dir = freshDir("faults_sigterm");
  for (const double at : {1.0, 3.5, 6.0, 9.0}) {
    const std::string name = "t" + std::to_string(static_cast<int>(at * 10));
    const fs::path run = dir / name;
    Background launch(launchCmd(dir, name, 14));
    ASSERT_TRUE(waitUntilRecording(run, at));
    ::kill(nlohmann::json::parse(readFile(run / "launch.json"))["pid"].get<int>(), SIGTERM);
    const auto r = launch.wait();
    EXPECT_EQ(r.code, 0) << r.output;
    const auto status = nlohmann::json::parse(readFile(run / "status.json"));
    EXPECT_FALSE(status["complete"].get<bool>()) << at;
    EXPECT_EQ(status["stopped"], "interrupted") << at;
    if (!fs::exists(run / "keyframes/poses.csv")) {
      EXPECT_FALSE(fs::exists(run / "trajectory.tum")) << at << ": a trajectory without keyframes";
      continue;
    }
    // The final path holds every keyframe the map holds, ids without a gap.
    expectNoKeyframeLost(run);
    EXPECT_EQ(status["trajectory"]["poses"].get<size_t>(), mapIds(run).size()) << at;
    EXPECT_GT(tumPoses(run / "pose.tum"), 0u) << at;
    // A stopped launch keeps its checkpoints: it can be resumed.
    EXPECT_TRUE(fs::exists(run / "checkpoint/session")) << at;
  }
}

TEST(Faults, ACheckpointOfAnotherSessionIsRefusedNamingTheFile) {
  const fs::path dir = freshDir("faults_session");
  const std::string a(32, 'a'), b(32, 'b');
  const std::string graph = bin("gcslam-graph") + " --config " + kConfig + " --lcm-url memq:// --out " + dir.string();
  // A first graph leaves its journal (its header names session a), stopped by SIGTERM.
  const auto first = runCmd("timeout -s TERM 1 " + graph + " --session " + a);
  ASSERT_TRUE(fs::exists(dir / "checkpoint/graph.journal")) << first.output;
  const std::string before = readFile(dir / "checkpoint/graph.journal");
  const auto r = runCmd("timeout -s TERM 5 " + graph + " --session " + b);
  EXPECT_EQ(r.code, 4) << r.output;
  EXPECT_NE(r.output.find((dir / "checkpoint/graph.journal").string() + ": byte"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("of session " + a), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--fresh"), std::string::npos) << r.output;
  EXPECT_EQ(readFile(dir / "checkpoint/graph.journal"), before) << "a refused checkpoint was overwritten";
  // --fresh discards it and starts afresh.
  const auto fresh = runCmd("timeout -s TERM 1 " + graph + " --session " + b + " --fresh");
  EXPECT_NE(fresh.output.find("--fresh: its checkpoint"), std::string::npos) << fresh.output;
  EXPECT_NE(fresh.output.find("a fresh start"), std::string::npos) << fresh.output;
}

TEST(Faults, AFullDiskLosesNothingAndEveryFileIsWrittenWhenSpaceReturns) {
  if (!haveNetns()) GTEST_SKIP() << "cannot create a private network namespace";
  if (runCmd("unshare --mount true").code != 0) GTEST_SKIP() << "cannot create a private mount namespace";
  const fs::path dir = freshDir("faults_disk_full");
  const fs::path mnt = dir / "tmpfs", run = mnt / "r";
  fs::create_directories(mnt);
  // The run folder on a 96 MB tmpfs of a private mount namespace. 4 s in, a filler takes every
  // byte left; 6 s later it goes: the modules write into a full disk for 6 s.
  const std::string script =
      "mount -t tmpfs -o size=96m tmpfs " + mnt.string() + " && " + kNetnsSetup + " && (" + gcslamExe() +
      " launch --config " + kConfig + " --input " + demo(16) + " --run-name r --logs-dir " + mnt.string() +
      " > " + (dir / "launch.out").string() + " 2>&1 & lp=$!; sleep 5; dd if=/dev/zero of=" + (mnt / "filler").string() +
      " bs=1M 2>/dev/null; df " + mnt.string() + " | tail -1 > " + (dir / "df.txt").string() + "; sleep 6; rm " +
      (mnt / "filler").string() + "; wait $lp; echo rc=$? >> " + (dir / "launch.out").string() +
      "; cp -r " + run.string() + " " + (dir / "copy").string() + ")";
  const auto r = runCmd("unshare --net --mount sh -c '" + script + "'");
  const std::string out = readFile(dir / "launch.out");
  EXPECT_NE(out.find("rc=0"), std::string::npos) << r.output << out;
  EXPECT_NE(readFile(dir / "df.txt").find("100%"), std::string::npos) << readFile(dir / "df.txt");
  const fs::path copy = dir / "copy";
  // It kept running and said so, once per file, not once per attempt.
  const auto status = nlohmann::json::parse(readFile(copy / "status.json"));
  EXPECT_TRUE(status["complete"].get<bool>()) << status.dump(2);
  double failures = 0;
  for (const auto& [name, m] : status["modules"].items())
    if (m.contains("values") && m["values"].contains("checkpoint_failures"))
      failures += m["values"]["checkpoint_failures"].get<double>();
  EXPECT_GT(failures, 0) << "nothing failed to write: the disk was never full?";
  size_t warnings = 0;
  for (const auto& e : fs::directory_iterator(copy))
    if (e.path().extension() == ".log") {
      const std::string log = readFile(e.path());
      for (size_t p = log.find("No space left on device"); p != std::string::npos;
           p = log.find("No space left on device", p + 1))
        ++warnings;
    }
  EXPECT_GT(warnings, 0u);
  EXPECT_LT(warnings, 60u) << "a warning per attempt, not per file";
  // Nothing half-written, every keyframe on disk and readable, the trajectory has them all.
  for (const auto& e : fs::recursive_directory_iterator(copy))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  expectNoKeyframeLost(copy);
  const auto map = runCmd(gcslamExe() + " map --run " + copy.string() + " --out " + (dir / "remap.pcd").string());
  EXPECT_EQ(map.code, 0) << map.output;
}
