// Coming back to a saved map (`gcslam run --map`): a session started with no pose is placed in
// the map and localises within the map's own accuracy; one in a world the map never saw is never
// placed; one that leaves the map runs on odometry and is held again when it comes back; a prior
// that cannot be used is refused naming the file and what is wrong.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <vector>

#include "gcslam/common/fs.hpp"
#include "process.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
namespace fs = std::filesystem;

namespace {

const std::string kDemo = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";

/// The saved map: the demo of world 4 (not a seed the defaults were tuned on), every module. One
/// per test (ctest runs tests in parallel processes: a shared folder would be made twice at once).
fs::path prior() {
  const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  const fs::path d = freshDir("sessions_prior_" + test) / "map";
  const auto r = runCmd(bin("gcslam") + " run --no-progress --no-checkpoint --config " + kDemo +
                        " --input 'sim:demo?seed=4' --out " + d.string());
  EXPECT_EQ(r.code, 0) << r.output;
  return d;
}

nlohmann::json readJson(const fs::path& p) { return nlohmann::json::parse(readFile(p)); }

/// The keyframe files of a run's store, in id order.
std::vector<fs::path> keyframeFiles(const fs::path& run) {
  std::vector<fs::path> v;
  for (const auto& e : fs::directory_iterator(run / "keyframes"))
    if (e.path().filename().string().rfind("keyframe_", 0) == 0) v.push_back(e.path());
  std::sort(v.begin(), v.end());
  return v;
}

CmdResult session(const std::string& input, const fs::path& out, const fs::path& map, const std::string& extra = "") {
  return runCmd(bin("gcslam") + " run --no-progress --no-checkpoint --config " + kDemo + " --input '" + input +
                "' --out " + out.string() + " --map " + map.string() + " " + extra);
}

}  // namespace

TEST(Sessions, AStartWithNoPoseIsPlacedInTheSavedMapAndLocalisesWithinTheMapsAccuracy) {
  // The same world, other sensor noise (seed 9), starting 25 s into the route: nothing tells the
  // session where it is but the map.
  const fs::path out = freshDir("sessions_localise") / "run";
  const fs::path map = prior();
  const auto r = session("sim:demo?world_seed=4&seed=9&start=25&duration=25", out, map);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto st = readJson(out / "status.json");
  const auto& s = st["session"];
  ASSERT_TRUE(s["relocalised"].get<bool>()) << s.dump(1);
  EXPECT_EQ(s["mode"], "localise");
  EXPECT_EQ(s["trajectory_frame"], "map");
  EXPECT_TRUE(s["on_map"].get<bool>());
  EXPECT_GE(s["map_matches"].get<int>(), 10) << s.dump(1);
  // Placed within the first 20 m (measured: 9 m on world 1).
  EXPECT_LT(s["relocalised_after_m"].get<double>(), 20.0) << s.dump(1);
  ASSERT_TRUE(s["T_map_session"].is_object());
  // In the map's frame, with no fit of its own: at most the map's ATE + 5 cm (the issue's
  // target), and never a metre off (a wrong placement).
  const auto m = readJson(out / "metrics.json")["in_map_frame"];
  std::printf("in the map's frame: ATE %.3f m (max %.3f), the map's own %.3f m; placed after %.1f m\n",
              m["ate_rmse_m"].get<double>(), m["ate_max_m"].get<double>(), m["map_ate_rmse_m"].get<double>(),
              s["relocalised_after_m"].get<double>());
  EXPECT_LE(m["ate_rmse_m"].get<double>(), m["map_ate_rmse_m"].get<double>() + 0.05);
  EXPECT_LT(m["ate_max_m"].get<double>(), 0.5);
  // pose.tum, every corrected pose, is in the map's frame too (those published before the
  // placement re-expressed).
  const auto e = runCmd(bin("gcslam") + " eval --segments 10 --gt " + (out / "gt.tum").string() + " --est " +
                        (out / "pose.tum").string() + " --in-frame-of " + map.string() + " --json " +
                        (out / "pose_in_map.json").string());
  ASSERT_EQ(e.code, 0) << e.output;
  EXPECT_LE(readJson(out / "pose_in_map.json")["ate"]["rmse"].get<double>(), m["map_ate_rmse_m"].get<double>() + 0.05)
      << e.output;
  // The mapping serves the saved OctoMap, unchanged, and makes none of its own.
  const auto& mapping = st["modules"]["mapping"]["values"];
  EXPECT_EQ(mapping["serving_saved_map"].get<double>(), 1);
  EXPECT_GE(mapping["octomap_published"].get<double>(), 1);
  EXPECT_FALSE(fs::exists(out / "map.bt"));
  EXPECT_FALSE(fs::exists(out / "keyframes"));
  // The graph moved into the map's frame and anchored keyframes to it.
  const auto& graph = st["modules"]["graph"]["values"];
  EXPECT_EQ(graph["relocalised"].get<double>(), 1);
  EXPECT_GE(graph["anchors"].get<double>(), 10);
}

TEST(Sessions, WhereNoDescriptorMatchesTheMapsOwnGpsFixesProposeThePlaceToVerify) {
  // Descriptors that never pass (threshold 0.0001): the map's places can then only be proposed
  // by the GPS fixes, the map's own (its gps.csv) against the session's. Verified and confirmed
  // as any other, they place the session; without them it is never placed.
  const fs::path dir = freshDir("sessions_gps"), map = prior();
  const std::string input = "sim:demo?world_seed=4&seed=9&start=25&duration=25";
  const std::string no_descriptors = "--set scancontext.distance_threshold=0.0001";
  const auto r = session(input, dir / "gps", map, no_descriptors);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto s = readJson(dir / "gps" / "status.json")["session"];
  ASSERT_TRUE(s["relocalised"].get<bool>()) << s.dump(1);
  const std::string attempts = readFile(dir / "gps" / "loop_attempts.csv");
  EXPECT_NE(attempts.find(",map_gps,"), std::string::npos);
  EXPECT_EQ(attempts.find(",map_descriptor,"), std::string::npos);
  const auto m = readJson(dir / "gps" / "metrics.json")["in_map_frame"];
  std::printf("placed by GPS guesses after %.1f m: ATE %.3f m in the map's frame (the map's own %.3f m)\n",
              s["relocalised_after_m"].get<double>(), m["ate_rmse_m"].get<double>(), m["map_ate_rmse_m"].get<double>());
  EXPECT_LE(m["ate_rmse_m"].get<double>(), m["map_ate_rmse_m"].get<double>() + 0.05);

  const auto off = session(input, dir / "no_gps", map, no_descriptors + " --set scancontext.relocalise.gps=false");
  ASSERT_EQ(off.code, 0) << off.output;
  EXPECT_FALSE(readJson(dir / "no_gps" / "status.json")["session"]["relocalised"].get<bool>());
}

TEST(Sessions, AStartInAWorldTheMapNeverSawIsNeverPlaced) {
  const fs::path out = freshDir("sessions_elsewhere") / "run";
  const auto r = session("sim:demo?world_seed=11&seed=5&duration=30", out, prior());
  ASSERT_EQ(r.code, 0) << r.output;
  const auto s = readJson(out / "status.json")["session"];
  EXPECT_FALSE(s["relocalised"].get<bool>()) << s.dump(1);
  EXPECT_EQ(s["map_matches"].get<int>(), 0);
  EXPECT_EQ(s["trajectory_frame"], "session");
  EXPECT_TRUE(s["T_map_session"].is_null());
  EXPECT_FALSE(readJson(out / "metrics.json").contains("in_map_frame"));
}

TEST(Sessions, APriorThatCannotBeUsedIsRefusedNamingTheFileAndWhatIsWrong) {
  const fs::path dir = freshDir("sessions_bad");
  const fs::path map = prior();
  const std::string input = "sim:demo?world_seed=4&seed=9&start=25&duration=8";
  auto refused = [&](const fs::path& map, const std::string& extra, const std::string& says) {
    const auto r = session(input, dir / "out", map, extra);
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << "expected '" << says << "' in:\n" << r.output;
  };
  // Not a run folder.
  fs::create_directories(dir / "empty");
  refused(dir / "empty", "", "not a run folder (no config_used.yaml)");
  // Another platform: a different LiDAR.
  refused(map, "--set drivers.velodyne.model=HDL64", "drivers.velodyne.model is VLP16 in");
  // A place database of another descriptor configuration.
  refused(map, "--set scancontext.sectors=30", "scancontext.bin");
  // A mode that does not exist.
  refused(map, "--map-mode merge", "map_mode must be localise or extend, not 'merge'");
  // A keyframe store that is not the places' own: another run's clouds under the same ids.
  const fs::path other = dir / "other";
  fs::copy(map, other, fs::copy_options::recursive);
  const fs::path first = keyframeFiles(other).front();
  {
    std::string bytes = readFile(first);
    bytes[20] ^= 0x01;  // the time field (after the 8-byte magic, the version and the id)
    std::ofstream(first, std::ios::binary | std::ios::trunc) << bytes;
  }
  refused(other, "", "the keyframe store and the places are not of one run");
  // A damaged keyframe file: used without it, and said.
  const fs::path damaged = dir / "damaged";
  fs::copy(map, damaged, fs::copy_options::recursive);
  fs::resize_file(keyframeFiles(damaged).back(), 30);
  const auto r = session(input, dir / "with_damage", damaged);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("the map is used without keyframe"), std::string::npos) << r.output;
  EXPECT_EQ(readJson(dir / "with_damage/status.json")["session"]["map_keyframes_left_out"].get<int>(), 1);
}

TEST(Sessions, ASessionThatLeavesTheMapGoesOnOdometryAndIsHeldAgainWhenItComesBack) {
  // The map: the first 25 s of the demo's loop. The session drives on around the loop (off the
  // map, more than 6 m from its keyframes, for about 15 s) and back onto it.
  const fs::path dir = freshDir("sessions_return");
  const auto p = runCmd(bin("gcslam") + " run --no-progress --no-checkpoint --config " + kDemo +
                        " --input 'sim:demo?seed=4&duration=25' --out " + (dir / "map").string());
  ASSERT_EQ(p.code, 0) << p.output;
  const auto r = session("sim:demo?world_seed=4&seed=12&start=20&duration=38", dir / "run", dir / "map",
                         "--set scancontext.relocalise.off_map_m=6");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("on odometry until it is back"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("back on the map"), std::string::npos) << r.output;
  const auto s = readJson(dir / "run/status.json")["session"];
  ASSERT_TRUE(s["relocalised"].get<bool>()) << s.dump(1);
  EXPECT_GE(s["left_map"].get<int>(), 1) << s.dump(1);
  EXPECT_GE(s["returned_to_map"].get<int>(), 1) << s.dump(1);
  EXPECT_TRUE(s["on_map"].get<bool>()) << s.dump(1);
  const auto m = readJson(dir / "run/metrics.json")["in_map_frame"];
  std::printf("left and came back: ATE %.3f m in the map's frame (max %.3f), the map's own %.3f m\n",
              m["ate_rmse_m"].get<double>(), m["ate_max_m"].get<double>(), m["map_ate_rmse_m"].get<double>());
  EXPECT_LE(m["ate_rmse_m"].get<double>(), m["map_ate_rmse_m"].get<double>() + 0.05);
}
