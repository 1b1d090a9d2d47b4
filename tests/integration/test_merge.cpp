// Sessions joined into one map (`gcslam merge`, `--map-mode extend`): two sessions of one world
// recorded on different days become one run folder in the first one's frame, within the
// sessions' own accuracy; a third session localises in it and extends it, so three chain; what
// cannot be joined is refused naming why, and nothing is written.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <vector>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/trajectory.hpp"
#include "process.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
namespace fs = std::filesystem;

namespace {

const std::string kDemo = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";

nlohmann::json readJson(const fs::path& p) { return nlohmann::json::parse(readFile(p)); }

CmdResult run(const std::string& input, const fs::path& out, const std::string& extra = "") {
  return runCmd(bin("gcslam") + " run --no-progress --no-checkpoint --config " + kDemo + " --input '" + input +
                "' --out " + out.string() + " " + extra);
}

/// ATE [m] of `run`'s trajectory.tum against its gt.tum with no fit of its own: in the frame of
/// map `frame_of` (that map's own alignment to the truth).
double ateInFrameOf(const fs::path& run, const fs::path& frame_of) {
  const fs::path json = run / "ate_in_frame.json";
  const auto e = runCmd(bin("gcslam") + " eval --gt " + (run / "gt.tum").string() + " --est " +
                        (run / "trajectory.tum").string() + " --in-frame-of " + frame_of.string() + " --json " +
                        json.string());
  EXPECT_EQ(e.code, 0) << e.output;
  return readJson(json)["ate"]["rmse"].get<double>();
}

size_t keyframeFiles(const fs::path& run) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(run / "keyframes"))
    n += e.path().filename().string().rfind("keyframe_", 0) == 0;
  return n;
}

}  // namespace

TEST(Merge, TwoSessionsBecomeOneMapThatAThirdLocalisesInAndExtends) {
  const fs::path dir = freshDir("merge_chain");
  // A: the demo of world 4. B: the same world a day later, other sensor noise, from 25 s on;
  // mapped on its own (no --map): nothing tells the merge where B is but the places.
  const fs::path a = dir / "a", b = dir / "b", c = dir / "c", d = dir / "d";
  ASSERT_EQ(run("sim:demo?seed=4", a).code, 0);
  ASSERT_EQ(run("sim:demo?world_seed=4&seed=9&start=25&duration=25&day=1", b).code, 0);
  const auto m = runCmd(bin("gcslam") + " merge " + a.string() + " " + b.string() + " -o " + c.string());
  ASSERT_EQ(m.code, 0) << m.output;
  std::printf("%s", m.output.c_str());

  const auto st = readJson(c / "status.json")["merge"];
  const size_t na = st["keyframes"]["a"], nb = st["keyframes"]["b"];
  EXPECT_EQ(st["sessions"].size(), 2u);
  EXPECT_EQ(st["b_id_offset"].get<int64_t>(), static_cast<int64_t>(na));
  EXPECT_GE(st["matches"].get<int>(), 20) << st.dump(1);
  EXPECT_LT(st["placed_after_m"].get<double>(), 20.0);
  // The solve brought the matched places together (measured 0.032 -> 0.007 m median) and moved
  // A by no more than centimetres.
  EXPECT_LT(st["solve"]["match_residual_median_after_m"].get<double>(),
            st["solve"]["match_residual_median_before_m"].get<double>());
  EXPECT_LT(st["solve"]["match_residual_median_after_m"].get<double>(), 0.02);
  EXPECT_LT(st["solve"]["a_moved_max_m"].get<double>(), 0.1);
  // One run folder: every keyframe, one trajectory, one database, both maps rebuilt.
  EXPECT_EQ(keyframeFiles(c), na + nb);
  EXPECT_EQ(readTum(c / "trajectory.tum").size(), na + nb);
  for (const char* f : {"scancontext.bin", "map.pcd", "map.bt", "loop_attempts.csv", "config_used.yaml", "gt.tum"})
    EXPECT_TRUE(fs::exists(c / f)) << f;
  EXPECT_FALSE(fs::exists(dir / "c.merging"));
  // Both sessions in A's frame, with no fit of their own, within the sessions' accuracy (each
  // about 0.014 m alone; a wrong placement would be metres).
  const double a_alone = ateInFrameOf(a, a), c_in_a = ateInFrameOf(c, a);
  std::printf("ATE in A's frame: A alone %.4f m, A and B merged %.4f m\n", a_alone, c_in_a);
  EXPECT_LT(c_in_a, a_alone + 0.02);

  // D, a day later again, extends C: placed in it, localised, and merged at the end.
  const auto r = run("sim:demo?world_seed=4&seed=11&start=5&duration=30&day=2", d, "--map " + c.string() + " --map-mode extend");
  ASSERT_EQ(r.code, 0) << r.output;
  const auto s = readJson(d / "status.json")["session"];
  ASSERT_TRUE(s["relocalised"].get<bool>()) << s.dump(1);
  EXPECT_EQ(s["mode"], "extend");
  ASSERT_TRUE(s.contains("extended")) << s.dump(1);
  EXPECT_EQ(s["extended"]["sessions"].get<int>(), 3);
  const auto in_map = readJson(d / "metrics.json")["in_map_frame"];
  EXPECT_LE(in_map["ate_rmse_m"].get<double>(), in_map["map_ate_rmse_m"].get<double>() + 0.05);
  // The session built its own map (extend keeps its clouds) and the three sessions are one.
  EXPECT_TRUE(fs::exists(d / "map.bt"));
  const fs::path e = d / "extended";
  EXPECT_EQ(keyframeFiles(e), na + nb + keyframeFiles(d));
  const double e_in_a = ateInFrameOf(e, a);
  std::printf("ATE in A's frame: three sessions %.4f m\n", e_in_a);
  EXPECT_LT(e_in_a, a_alone + 0.03);
}

TEST(Merge, SessionsThatCannotBeJoinedAreRefusedAndNothingIsWritten) {
  const fs::path dir = freshDir("merge_refused");
  const fs::path a = dir / "a", elsewhere = dir / "elsewhere";
  ASSERT_EQ(run("sim:demo?seed=4&duration=30", a).code, 0);
  ASSERT_EQ(run("sim:demo?world_seed=11&seed=5&duration=30&day=1", elsewhere).code, 0);
  auto refused = [&](const fs::path& x, const fs::path& y, const fs::path& out, const std::string& says) {
    const auto r = runCmd(bin("gcslam") + " merge --no-progress " + x.string() + " " + y.string() + " -o " + out.string());
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << "expected '" << says << "' in:\n" << r.output;
  };
  // A world the first never saw: no place agrees.
  refused(a, elsewhere, dir / "out1", "was never placed in");
  EXPECT_FALSE(fs::exists(dir / "out1"));
  EXPECT_FALSE(fs::exists(dir / "out1.merging"));
  // One clock cannot hold two sessions at once.
  refused(a, a, dir / "out2", "overlap");
  // Not a run folder; an output that holds something.
  fs::create_directories(dir / "empty");
  refused(dir / "empty", elsewhere, dir / "out3", "gcslam merge A " + (dir / "empty").string() + ": not a finished run folder");
  refused(a, elsewhere, a, "exists and is not an empty folder");
  // Another platform.
  const fs::path other = dir / "other";
  fs::copy(elsewhere, other, fs::copy_options::recursive);
  {
    std::string cfg = readFile(other / "config_used.yaml");
    const auto at = cfg.find("sensor_height_m:");
    ASSERT_NE(at, std::string::npos);
    cfg.replace(at, cfg.find('\n', at) - at, "sensor_height_m: 1.5");
    writeFileAtomic(other / "config_used.yaml", cfg);
  }
  refused(a, other, dir / "out4", "made on another platform: scancontext.sensor_height_m");
}
