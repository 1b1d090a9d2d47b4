// gcslam run --resume (issue 25, docs/DECISIONS.md 79): an offline run killed with SIGKILL or
// stopped with Ctrl-C continues from its last cut and ends with the outputs of a run that was
// never stopped; a checkpoint in the way of a new run, or a damaged one, is refused naming the
// file.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include <nlohmann/json.hpp>

#include <fstream>
#include <map>

#include "gcslam/common/fs.hpp"
#include "process.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
namespace fs = std::filesystem;

namespace {

const std::string kConfig = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";

std::string runCommand(const fs::path& out, const std::string& extra = {}) {
  return bin("gcslam") + " run --no-progress --config " + kConfig + " --input sim:demo --out " + out.string() + " " + extra;
}

/// Runs `command` in the background and sends it `signal` `delay_s` after `file` appears (a cut on
/// disk: the run is under way and has something to resume from). The shell's exit code.
CmdResult signalAfter(const std::string& command, const fs::path& file, double delay_s, const char* signal) {
  return runCmd("sh -c '" + command + " & p=$!; while [ ! -f " + file.string() + " ]; do sleep 0.05; done; sleep " +
                std::to_string(delay_s) + "; kill -" + signal + " $p; wait $p'");
}

std::map<std::string, std::string> eventsByIndex(const fs::path& log, std::vector<std::string>* channels) {
  ::lcm::LogFile f(log.string(), "r");
  EXPECT_TRUE(f.good()) << log;
  std::map<std::string, std::string> out;
  for (const ::lcm::LogEvent* e = f.readNextEvent(); e; e = f.readNextEvent()) {
    channels->push_back(e->channel);
    out[std::to_string(e->eventnum)] = std::to_string(e->timestamp) + " " + e->channel + " " +
                                       std::string(static_cast<const char*>(e->data), static_cast<size_t>(e->datalen));
  }
  return out;
}

}  // namespace

TEST(RunResume, ARunKilledTwiceAndResumedEndsWithTheOutputsOfAnUninterruptedRun) {
  const fs::path dir = freshDir("run_resume");
  const fs::path whole = dir / "whole" / "run", killed = dir / "killed" / "run";
  {
    const auto r = runCmd(runCommand(whole, "--record " + (dir / "whole.lcmlog").string()));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_FALSE(fs::exists(whole / "checkpoint")) << "a run that read its whole input keeps no checkpoint";
  }
  const fs::path cut = killed / "checkpoint" / "run.cut";
  {
    const auto r = signalAfter(runCommand(killed, "--record " + (dir / "killed.lcmlog").string()), cut, 3.0, "KILL");
    ASSERT_EQ(r.code, 128 + 9) << r.output;
    ASSERT_TRUE(fs::exists(cut));
    ASSERT_FALSE(fs::exists(killed / "trajectory.tum")) << "killed before the end, it wrote no outputs";
  }
  // Killed again while resuming, then resumed to the end.
  {
    const auto r = runCmd("sh -c '" + bin("gcslam") + " run --no-progress --resume " + killed.string() +
                          " & p=$!; sleep 6; kill -KILL $p; wait $p'");
    ASSERT_EQ(r.code, 128 + 9) << r.output;
  }
  const auto r = runCmd(bin("gcslam") + " run --no-progress --resume " + killed.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("resuming " + killed.string() + " from its cut"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(killed / "checkpoint")) << "the resumed run read the rest of the input";

  // Bit for bit: the trajectories, the maps, the place database and every keyframe file.
  for (const char* f : {"trajectory.tum", "trajectory_kitti.txt", "pose.tum", "odometry.tum", "gps.csv", "gt.tum",
                        "metrics.json", "map.pcd", "map.bt", "scancontext.bin", "scancontext_queries.csv",
                        "loop_attempts.csv", "config_used.yaml"})
    EXPECT_TRUE(readFile(whole / f) == readFile(killed / f)) << f << " differs from the uninterrupted run's";
  size_t keyframe_files = 0;
  for (const auto& e : fs::directory_iterator(whole / "keyframes")) {
    ++keyframe_files;
    EXPECT_TRUE(readFile(e.path()) == readFile(killed / "keyframes" / e.path().filename())) << e.path().filename();
  }
  EXPECT_GT(keyframe_files, 100u);

  // status.json: the same but for where it resumed and the OctoMap's rebuild figures (a resumed
  // mapping knows each keyframe's cast pose as it was inserted, not as a rebuild re-cast it, so
  // it rebuilds, and holds rebuilds back for their period, at other moments).
  auto a = nlohmann::json::parse(readFile(whole / "status.json"));
  auto b = nlohmann::json::parse(readFile(killed / "status.json"));
  ASSERT_TRUE(b.contains("resumes")) << b.dump(2);
  EXPECT_GE(b["resumes"].size(), 1u);
  EXPECT_GT(b["resumes"][0]["at_scan"].get<int>(), 0);
  b.erase("resumes");
  for (auto* s : {&a, &b})
    for (const char* k : {"rebuilds", "rebuilds_held", "rebuild_waiting_keyframes", "rebuild_behind_s"})
      (*s)["modules"]["mapping"]["values"].erase(k);
  EXPECT_TRUE(a == b) << "status.json differs beyond resumes and rebuilds:\n" << a.dump(2) << "\n" << b.dump(2);

  // timing.csv: one row per scan of the whole input, each once (the killed processes' rows kept).
  std::ifstream timing(killed / "timing.csv");
  std::string line;
  std::getline(timing, line);
  int64_t expected = 0;
  while (std::getline(timing, line)) EXPECT_EQ(std::stoll(line.substr(0, line.find(','))), expected++) << line;
  EXPECT_EQ(expected, a["input"]["scans"].get<int64_t>());

  // The recording: the same events, numbered alike; only the OctoMaps published between a
  // resume and the end (cast again from the store) and the status reports (handler times) differ.
  std::vector<std::string> channels_a, channels_b;
  const auto ea = eventsByIndex(dir / "whole.lcmlog", &channels_a), eb = eventsByIndex(dir / "killed.lcmlog", &channels_b);
  ASSERT_EQ(channels_a, channels_b);
  size_t differing = 0;
  for (size_t i = 0; i < channels_a.size(); ++i) {
    const std::string k = std::to_string(i);
    if (channels_a[i] == "GCSLAM_OCTOMAP" || channels_a[i] == "GCSLAM_STATUS") continue;
    if (ea.at(k) != eb.at(k) && differing++ < 3) ADD_FAILURE() << "event " << i << " on " << channels_a[i] << " differs";
  }
  EXPECT_EQ(differing, 0u);
}

TEST(RunResume, AStoppedRunResumesAndACheckpointInTheWayOrDamagedIsRefused) {
  // 50 s of the demo: long enough to be stopped 1 s after its first cut (with the simulator read
  // ahead on its own thread, 25 s of it were done before that).
  const fs::path dir = freshDir("run_resume_refused");
  const fs::path out = dir / "run";
  const std::string shorter = bin("gcslam") + " run --no-progress --config " + kConfig +
                              " --input \"sim:demo?duration=50\" --modules odometry,gravity,graph --out " + out.string();
  {
    const auto r = signalAfter(shorter, out / "checkpoint" / "run.cut", 1.0, "INT");
    ASSERT_EQ(r.code, 3) << r.output;
    EXPECT_NE(r.output.find("gcslam run --resume " + out.string() + " continues it"), std::string::npos) << r.output;
    const auto st = nlohmann::json::parse(readFile(out / "status.json"));
    EXPECT_FALSE(st["complete"].get<bool>());
    EXPECT_TRUE(st["resumable"].get<bool>());
  }
  {
    // A new run into the folder would destroy what --resume needs.
    const auto r = runCmd(shorter);
    EXPECT_EQ(r.code, 4) << r.output;
    EXPECT_NE(r.output.find("holds the checkpoint of a run that did not finish"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("--fresh"), std::string::npos) << r.output;
  }
  {
    const auto r = runCmd(bin("gcslam") + " run --resume " + out.string() + " --config " + kConfig);
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("excludes"), std::string::npos) << r.output;
  }
  const fs::path cut = out / "checkpoint" / "run.cut";
  const std::string good = readFile(cut);
  {
    std::string bad = good;
    bad[bad.size() / 2] = static_cast<char>(bad[bad.size() / 2] ^ 0x10);
    writeFileAtomic(cut, bad);
    const auto r = runCmd(bin("gcslam") + " run --no-progress --resume " + out.string());
    EXPECT_EQ(r.code, 4) << r.output;
    EXPECT_NE(r.output.find(cut.string()), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("byte"), std::string::npos) << r.output;
    EXPECT_EQ(readFile(cut), bad) << "a refused checkpoint is left as it was";
  }
  writeFileAtomic(cut, good);
  {
    const auto r = runCmd(bin("gcslam") + " run --no-progress --resume " + out.string());
    ASSERT_EQ(r.code, 0) << r.output;
    const auto st = nlohmann::json::parse(readFile(out / "status.json"));
    EXPECT_TRUE(st["complete"].get<bool>());
    EXPECT_EQ(st["resumes"].size(), 1u);
    EXPECT_FALSE(fs::exists(out / "checkpoint"));
  }
  {
    const auto r = runCmd(bin("gcslam") + " run --no-progress --resume " + out.string());
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("holds no checkpoint of gcslam run"), std::string::npos) << r.output;
  }
  {
    // --fresh discards an unfinished run's checkpoint and starts again.
    const auto stopped = signalAfter(shorter, out / "checkpoint" / "run.cut", 0.5, "INT");
    ASSERT_EQ(stopped.code, 3) << stopped.output;
    const auto r = runCmd(shorter + " --fresh");
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_FALSE(nlohmann::json::parse(readFile(out / "status.json")).contains("resumes"));
  }
}
