// scripts/bench and bench_results: the tables from known trajectories, the whole suite at its
// smoke size (every table and plot made, every figure finite and within broad bounds), and a
// missing data folder.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "data_dir.hpp"
#include "gcslam/common/fs.hpp"
#include "process.hpp"
#include "results.hpp"

namespace fs = std::filesystem;
using gcslam::testdata::runCmd;

namespace {

/// A straight 100 m drive at 1 m/s whose height drifts linearly by `dz_end` (and is offset
/// sideways by `dy`): TUM, one pose a second.
void writeDrive(const fs::path& path, double dz_end, double dy = 0) {
  fs::create_directories(path.parent_path());
  std::ofstream f(path);
  for (int k = 0; k <= 100; ++k) f << 1000.0 + k << " " << k << " " << dy << " " << dz_end * k / 100.0 << " 0 0 0 1\n";
}

double at(const nlohmann::json& j, const std::string& pointer) {
  const auto& v = j.at(nlohmann::json::json_pointer(pointer));
  return v.is_null() ? std::nan("") : v.get<double>();
}

std::string benchCmd(const fs::path& root, const std::string& args) {
  return "GCSLAM_BUILD_DIR='" + fs::path(GCSLAM_BIN_DIR).parent_path().string() + "' '" +
         std::string(GCSLAM_SOURCE_DIR) + "/scripts/bench' --no-build --smoke --work '" + (root / "work").string() +
         "' --out '" + (root / "out").string() + "' " + args;
}

}  // namespace

TEST(BenchResults, TablesOfKnownTrajectoriesWithTheTestsAndTheMissingRunsNamed) {
  const fs::path work = gcslam::testdata::freshDir("bench_known");
  // Two seeds of the park: the odometry ends 3 m (seed 1) and 2.5 m (seed 2) high, the full
  // system 0.1 and 0.2 m; the loops run of seed 2 is missing.
  for (int seed : {1, 2}) {
    const fs::path base = work / "park" / ("seed" + std::to_string(seed));
    writeDrive(base / "gt.tum", 0);
    writeDrive(base / "odometry" / "trajectory.tum", seed == 1 ? 3.0 : 2.5);
    writeDrive(base / "full" / "trajectory.tum", seed == 1 ? 0.1 : 0.2);
    if (seed == 1) writeDrive(base / "loops" / "trajectory.tum", 1.0);
    // bench_scancontext --eval's figures: seed 1 closed 4 of 6 revisits, seed 2 2 of 7.
    const nlohmann::json loops = {{"keyframes", 100},
                                  {"revisits", seed == 1 ? 6 : 7},
                                  {"attempts", 5},
                                  {"accepted", seed == 1 ? 4 : 2},
                                  {"wrong", 0},
                                  {"precision_pct", 100.0},
                                  {"recall_pct", seed == 1 ? 100.0 * 4 / 6 : 100.0 * 2 / 7},
                                  {"worst_error_m", 0.05},
                                  {"worst_error_deg", 0.2},
                                  {"verify_median_ms", seed == 1 ? 41.7 : 56.4}};
    gcslam::writeFileAtomic(base / "full" / "loops.json", loops.dump());
    if (seed == 1) gcslam::writeFileAtomic(base / "loops" / "loops.json", loops.dump());
  }
  const auto r = gcslam::bench::collect(work, work / "no_data");
  ASSERT_EQ(r.scenarios.size(), 1u);
  const auto& park = r.scenarios[0];
  EXPECT_EQ(park.seeds, (std::vector<int>{1, 2}));
  ASSERT_TRUE(park.cells.at("odometry")[0].traj);
  EXPECT_NEAR(park.cells.at("odometry")[0].traj->start_end_height_err_m, 3.0, 1e-6);
  EXPECT_NEAR(park.cells.at("odometry")[1].traj->worst_height_err_m, 2.5, 1e-6);
  EXPECT_NEAR(park.cells.at("full")[1].traj->start_end_height_err_m, 0.2, 1e-6);
  EXPECT_FALSE(park.cells.at("loops")[1].traj);
  EXPECT_NE(park.cells.at("loops")[1].missing.find("seed2/loops"), std::string::npos);
  ASSERT_TRUE(park.cells.at("full")[1].loops);
  EXPECT_EQ(park.cells.at("full")[1].loops->revisits, 7);
  EXPECT_NEAR(park.cells.at("full")[1].loops->verify_median_ms, 56.4, 1e-9);

  const auto j = gcslam::bench::toJson(r);
  bool found = false;
  for (const auto& s : j.at("significance"))
    if (s.at("configuration") == "odometry") {
      found = true;
      EXPECT_EQ(s.at("result").at("pairs"), 2);
      EXPECT_NEAR(s.at("result").at("mean_difference").get<double>(), (2.9 + 2.3) / 2, 1e-6);
      EXPECT_NEAR(s.at("result").at("rank_biserial").get<double>(), 1.0, 1e-9);     // worse on both seeds
      EXPECT_NEAR(s.at("result").at("wilcoxon").at("p").get<double>(), 0.5, 1e-9);  // 2 / 2^2
    }
  EXPECT_TRUE(found);
  const std::string md = gcslam::bench::resultsMarkdown(r, {});
  EXPECT_NE(md.find("| odometry alone | 2.750 ± 0.354 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 2 of 2 |"), std::string::npos) << md;  // both odometry runs beyond the 2 m line
  EXPECT_NE(md.find("seed2/loops was not made"), std::string::npos) << md;
  // The loops over both seeds, and the targets on the worst seed of the loops configuration.
  EXPECT_NE(md.find("| park (VLP-16, 2 seeds) | full system | 200 | 13 | 10 | 6 (0) | 100 % | 29-67 % | 46 % (6 of 13) "
                    "| 0.050 m, 0.20 deg | 41.7-56.4 ms |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("loop-closure recall, lowest seed | 67 % | >= 80 % (issue 12) | **missed** |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("VLP-16 verification median, slowest seed | 41.7 ms | <= 50.0 ms (issue 12) | met |"),
            std::string::npos)
      << md;
}

TEST(Bench, WithoutTheDataFolderTheKittiRowsSayWhereItLooked) {
  const fs::path root = gcslam::testdata::freshDir("bench_no_data");
  const auto res =
      runCmd("GCSLAM_DATA_DIR='" + (root / "absent").string() + "' " + benchCmd(root, "--only kitti,graph"));
  ASSERT_EQ(res.code, 0) << res.output;
  EXPECT_NE(res.output.find("data absent (looked in " + (root / "absent").string()), std::string::npos) << res.output;
  const std::string md = gcslam::readFile(root / "out" / "RESULTS.md");
  EXPECT_NE(md.find("KITTI rows: data absent (looked in " + (root / "absent").string()), std::string::npos) << md;
  EXPECT_TRUE(fs::exists(root / "out" / "graph_update_time.png"));
}

TEST(Bench, AFailedExperimentIsNamedWithItsLogTheOthersStillRunAndTheExitCodeSaysSo) {
  const fs::path root = gcslam::testdata::freshDir("bench_failure");
  // A build folder whose bench_graph fails; the real gcslam and bench_results beside it.
  const fs::path bin = root / "build" / "bin";
  fs::create_directories(bin);
  fs::create_symlink(gcslam::testdata::bin("gcslam"), bin / "gcslam");
  fs::create_symlink(gcslam::testdata::bin("bench_results"), bin / "bench_results");
  fs::create_symlink(gcslam::testdata::bin("bench_scancontext"), bin / "bench_scancontext");
  gcslam::writeFileAtomic(bin / "bench_graph", "#!/bin/sh\necho 'bench_graph: out of luck' >&2\nexit 1\n");
  fs::permissions(bin / "bench_graph", fs::perms::owner_all);
  const std::string cmd = "GCSLAM_DATA_DIR='" + (root / "absent").string() + "' GCSLAM_BUILD_DIR='" +
                          (root / "build").string() + "' '" + GCSLAM_SOURCE_DIR + "/scripts/bench' --no-build --smoke " +
                          "--only graph,kitti --work '" + (root / "work").string() + "' --out '" +
                          (root / "out").string() + "'";
  const auto res = runCmd(cmd);
  EXPECT_EQ(res.code, 1) << res.output;
  const std::string log = (root / "work" / "logs" / "graph.log").string();
  EXPECT_NE(res.output.find("graph                        FAILED after"), std::string::npos) << res.output;
  EXPECT_NE(res.output.find("(log: " + log + ")"), std::string::npos) << res.output;
  EXPECT_NE(gcslam::readFile(log).find("out of luck"), std::string::npos);
  // The others still ran: the results were written, naming the failure and the absent data.
  const std::string md = gcslam::readFile(root / "out" / "RESULTS.md");
  EXPECT_NE(md.find("| graph | failed |"), std::string::npos) << md;
  EXPECT_NE(md.find("KITTI rows: data absent"), std::string::npos) << md;
}

TEST(Bench, TheSmokeSuiteWritesEveryTableAndPlotWithSaneFigures) {
  const fs::path root = gcslam::testdata::freshDir("bench_smoke");
  const bool kitti = fs::exists(gcslam::testdata::kittiDrive0013());
  const auto res = runCmd(benchCmd(root, ""));
  ASSERT_EQ(res.code, 0) << res.output;
  for (const char* png : {"park_height.png", "park_ate_over_time.png", "graph_update_time.png",
                          "park_map_side_gravity.png", "park_map_side_no_gravity.png"})
    EXPECT_GT(fs::file_size(root / "out" / png), 10000u) << png;
  const std::string md = gcslam::readFile(root / "out" / "RESULTS.md");
  for (const char* table : {"## 1. Park", "## 2. Farm", "## 3. Urban and KITTI", "## 4. Significance", "## 5. Height",
                            "## 6. Cost", "## 7. Loop closure", "## How this was made"})
    EXPECT_NE(md.find(table), std::string::npos) << table;
  const auto j = nlohmann::json::parse(gcslam::readFile(root / "out" / "results.json"));
  EXPECT_FALSE(j.at("commit").get<std::string>().empty());
  for (const char* scenario : {"park", "farm", "urban"})
    for (const auto& v : gcslam::bench::variants()) {
      const std::string base = std::string("/scenarios/") + scenario + "/configurations/" + v.id + "/runs";
      ASSERT_EQ(j.at(nlohmann::json::json_pointer(base)).size(), 2u) << base;
      for (int k = 0; k < 2; ++k) {
        const std::string run = base + "/" + std::to_string(k) + "/trajectory";
        ASSERT_TRUE(j.contains(nlohmann::json::json_pointer(run))) << run << ": " << j.dump().substr(0, 2000);
        EXPECT_LT(at(j, run + "/ate_rmse_m"), 5.0) << run;  // NaN fails too
        EXPECT_LT(std::fabs(at(j, run + "/start_end_height_err_m")), 5.0) << run;
        EXPECT_GT(at(j, run + "/poses"), 5) << run;
        if (v.id != "loops" && v.id != "full") continue;
        const std::string loops = base + "/" + std::to_string(k) + "/loops";
        ASSERT_TRUE(j.contains(nlohmann::json::json_pointer(loops))) << loops;
        EXPECT_GT(at(j, loops + "/keyframes"), 5) << loops;
        EXPECT_GE(at(j, loops + "/attempts"), at(j, loops + "/accepted")) << loops;
        EXPECT_GE(at(j, loops + "/accepted"), at(j, loops + "/wrong")) << loops;
      }
    }
  for (const char* scenario : {"park", "farm", "urban"}) {
    const std::string c = std::string("/cost/") + scenario + "/cost";
    EXPECT_GT(at(j, c + "/real_time_factor"), 0.1) << c;
    EXPECT_GT(at(j, c + "/peak_rss_mib"), 10) << c;
    EXPECT_GT(at(j, c + "/per_scan/odometry/median_ms"), 0) << c;
  }
  int tests = 0;
  for (const auto& s : j.at("significance"))
    if (s.at("result").at("pairs") == 2) {
      ++tests;
      EXPECT_TRUE(s.at("result").at("wilcoxon").at("p").is_number());
    }
  EXPECT_EQ(tests, 3 * 6);
  if (!kitti) GTEST_SKIP() << "KITTI rows not checked: real data not found at " << gcslam::testdata::kittiDrive0013();
  for (const char* import : {"corrected", "uncorrected"}) {
    const std::string run = std::string("/kitti/") + import + "/configurations/full/runs/0/trajectory";
    EXPECT_LT(at(j, run + "/ate_rmse_m"), 2.0) << run;
    EXPECT_LT(at(j, std::string("/peers/kitti_") + import + "/trajectory/ate_rmse_m"), 2.0) << import;
  }
}
