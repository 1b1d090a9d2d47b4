// `gcslam run` end to end: determinism, inputs of every kind, and clear errors.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>

#include "data_dir.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/lcm/convert.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/io/rawlog.hpp"
#include "process.hpp"
#include "synthetic_rawlog.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
namespace fs = std::filesystem;

namespace {

const std::string kConfig = std::string(GCSLAM_SOURCE_DIR) + "/configs/kitti.yaml";

fs::path writeSmallRawlog(const fs::path& dir) { return writeSyntheticRawlog(dir / "small.rawlog"); }

std::string runGcslam(const std::string& args) {
  const auto r = runCmd(bin("gcslam") + " " + args);
  EXPECT_EQ(r.code, 0) << r.output;
  return r.output;
}

}  // namespace

TEST(Run, TwiceGivesByteIdenticalOutputs) {
  const fs::path dir = freshDir("determinism");
  const fs::path input = writeSmallRawlog(dir);
  runGcslam("run --no-progress --config " + kConfig + " --input " + input.string() + " --out " +
            (dir / "a").string());
  runGcslam("run --no-progress --config " + kConfig + " --input " + input.string() + " --out " +
            (dir / "b").string());
  // The mapping on the run's own thread instead of its own (decision 88): the same outputs.
  runGcslam("run --no-progress --config " + kConfig + " --input " + input.string() + " --out " +
            (dir / "c").string() + " --set runtime.module_threads=false");
  // Everything but the machine's measurements (timing.csv, the modules' timings, resources.json,
  // plots/), the keyframe store's files included.
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir / "a")) {
    const fs::path rel = fs::relative(e.path(), dir / "a");
    const std::string name = rel.begin()->string();
    if (name == "timing.csv" || name == "scancontext_timing.csv" || name == "mapping_timing.csv" ||
        name == "octomap_rebuilds.csv" || name == "resources.json" || name == "plots" || e.is_directory())
      continue;
    for (const std::string run : {"b", "c"}) {
      if (run == "c" && name == "config_used.yaml") continue;  // it says module_threads: false
      const fs::path other = dir / run / rel;
      ASSERT_TRUE(fs::exists(other)) << other;
      EXPECT_EQ(readFile(e.path()), readFile(other)) << run << "/" << rel;
    }
    ++compared;
  }
  // config_used.yaml, status.json, the graph's keyframe trajectory in both formats, every
  // corrected pose, the place database and the loop search's record, the maps and the keyframe
  // store (kitti.yaml's modules: odometry, gravity, scancontext, graph, mapping).
  for (const char* f : {"map.pcd", "map.bt", "keyframes/poses.csv", "keyframes/keyframe_000000.bin"})
    EXPECT_TRUE(fs::exists(dir / "a" / f)) << f;
  EXPECT_GE(compared, 13);
  for (const char* f : {"trajectory.tum", "trajectory_kitti.txt", "pose.tum"})
    EXPECT_TRUE(fs::exists(dir / "a" / f) && fs::exists(dir / "b" / f)) << f;
  EXPECT_EQ(readTum(dir / "a/pose.tum").size(), 20u);
  EXPECT_GE(readTum(dir / "a/trajectory.tum").size(), 2u);
  // The measurements are there: one timing row per scan, and resources.
  const std::string timing = readFile(dir / "a/timing.csv");
  EXPECT_EQ(std::count(timing.begin(), timing.end(), '\n'), 21) << timing.substr(0, 200);
  EXPECT_EQ(timing.rfind("scan,utime,input_ms,", 0), 0u);
  EXPECT_NE(timing.find(",total_ms\n"), std::string::npos);
  const auto res = nlohmann::json::parse(readFile(dir / "a/resources.json"));
  EXPECT_GT(res["peak_rss_mib"].get<double>(), 1.0);
  const auto st = nlohmann::json::parse(readFile(dir / "a/status.json"));
  EXPECT_EQ(st["input"]["scans"], 20);
  EXPECT_EQ(st["input"]["per_kind"]["imu"], 200);
  EXPECT_EQ(st["input"]["per_kind"]["gps"], 2);
}

TEST(Run, LcmLogInputReplaysInputChannelsOnly) {
  const fs::path dir = freshDir("lcmlog");
  const fs::path log = dir / "in.lcmlog";
  {
    ::lcm::LogFile f(log.string(), "w");
    ASSERT_TRUE(f.good());
    for (int k = 0; k < 30; ++k) {
      ImuSample s;
      s.utime = 1000000 + k * 10000;
      s.specific_force << 0, 0, 9.81;
      auto m = gcslam::lcm::toLcm(s);
      std::vector<uint8_t> b(m.getEncodedSize());
      m.encode(b.data(), 0, static_cast<int>(b.size()));
      ::lcm::LogEvent e;
      e.eventnum = k;
      e.timestamp = s.utime;
      e.channel = k % 3 == 0 ? "SOMETHING_ELSE" : "GCSLAM_IMU";
      e.datalen = static_cast<int32_t>(b.size());
      e.data = b.data();
      ASSERT_EQ(f.writeEvent(&e), 0);
    }
  }
  // IMU only: the run fails, saying what the log held, after status.json recorded it.
  const auto r = runCmd(bin("gcslam") + " run --no-progress --config " + kConfig + " --input " + log.string() +
                        " --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("holds no LiDAR scan the stack can use; it held: 20 imu, 10 channel SOMETHING_ELSE (not used)"),
            std::string::npos) << r.output;
  const auto st = nlohmann::json::parse(readFile(dir / "out/status.json"));
  EXPECT_EQ(st["input"]["per_kind"]["imu"], 20);
  EXPECT_EQ(st["input"]["unused"]["channel SOMETHING_ELSE"], 10);
}

TEST(Run, KittiDriveFolderAsInput) {
  const fs::path drive = kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  const fs::path dir = freshDir("kitti_dir");
  runGcslam("run --no-progress --config " + kConfig + " --input " + drive.string() + " --out " +
            (dir / "out").string());
  const auto st = nlohmann::json::parse(readFile(dir / "out/status.json"));
  EXPECT_EQ(st["input"]["scans"], 144);
  EXPECT_EQ(st["input"]["per_kind"]["imu"], 144);
  EXPECT_TRUE(st["input"]["rejected"].empty()) << st["input"]["rejected"].dump();
}

TEST(Run, ErrorsAreClearAndWriteNothing) {
  const fs::path dir = freshDir("errors");
  const fs::path input = writeSmallRawlog(dir);
  auto r = runCmd(bin("gcslam") + " run --config " + kConfig + " --input " + input.string() +
                  " --out " + (dir / "o1").string() + " --modules nosuchmodule");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("module 'nosuchmodule' is not part of this build"), std::string::npos)
      << r.output;
  r = runCmd(bin("gcslam") + " run --config " + kConfig + " --input " + input.string() +
             " --out " + (dir / "o2").string() + " --set runtime.bogus=1");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("unknown key 'runtime.bogus'"), std::string::npos) << r.output;
  r = runCmd(bin("gcslam") + " run --config " + kConfig + " --input /nonexistent/x.rawlog --out " +
             (dir / "o3").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("/nonexistent/x.rawlog does not exist"), std::string::npos) << r.output;
  // A cut input: the outputs of its good part, the damage named, and the partial exit code.
  {
    const std::string all = readFile(input);
    writeFileAtomic(dir / "cut.rawlog", all.substr(0, all.size() / 2));
  }
  r = runCmd(bin("gcslam") + " run --no-progress --config " + kConfig + " --input " +
             (dir / "cut.rawlog").string() + " --out " + (dir / "o4").string());
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("input damaged: " + (dir / "cut.rawlog").string() + ", record"), std::string::npos) << r.output;
  const auto st = nlohmann::json::parse(readFile(dir / "o4/status.json"));
  EXPECT_FALSE(st["input"]["complete"].get<bool>());
  EXPECT_GT(st["input"]["scans"].get<int>(), 0);
  EXPECT_FALSE(fs::exists(dir / "o1"));
}

TEST(Import, KittiCommandLine) {
  const fs::path drive = kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  const fs::path dir = freshDir("import_kitti");
  const std::string out = runGcslam("import kitti " + drive.string() + " -o " +
                                    (dir / "d.rawlog").string() + " --no-progress");
  EXPECT_NE(out.find("144 scans"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(dir / "d.rawlog"));
  EXPECT_TRUE(fs::exists(dir / "d.gt.tum"));
  auto r = runCmd(bin("gcslam") + " import kitti /nonexistent -o " + (dir / "x.rawlog").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("/nonexistent"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "x.rawlog"));
}

TEST(Eval, CommandLineWritesTheFixedJsonKeys) {
  const fs::path dir = freshDir("eval_cli");
  std::vector<StampedPose> gt, est;
  for (int i = 0; i < 300; ++i) {
    StampedPose p;
    p.utime = 1000000 + 100000LL * i;
    p.T.translation() << i * 1.0, 10 * std::sin(0.02 * i), 0.5 * std::sin(0.01 * i);
    p.T.linear() = rotationYpr(0.2 * std::cos(0.02 * i), 0, 0);
    gt.push_back(p);
    p.T.translation() += Eigen::Vector3d(0.1, -0.05, 0.02 * i / 300.0);
    p.utime += 3000;  // 3 ms off: within the 10 ms association tolerance
    est.push_back(p);
  }
  writeTum(dir / "gt.tum", gt);
  writeTum(dir / "est.tum", est);
  const auto out = runGcslam("eval --gt " + (dir / "gt.tum").string() + " --est " +
                             (dir / "est.tum").string() + " --segments 50,100 --json " +
                             (dir / "m.json").string() + " --plots " + (dir / "plots").string());
  EXPECT_NE(out.find("KITTI metric"), std::string::npos) << out;
  const auto j = nlohmann::json::parse(readFile(dir / "m.json"));
  for (const char* k : {"rmse", "mean", "median", "std", "min", "max", "n"})
    EXPECT_TRUE(j["ate"].contains(k)) << k;
  EXPECT_EQ(j["ate"]["n"], 300);
  EXPECT_TRUE(j["kitti"].contains("t_rel_pct") && j["kitti"].contains("r_rel_deg_per_100m") &&
              j["kitti"].contains("segments"));
  EXPECT_GT(j["kitti"]["segments"].get<int>(), 0);
  EXPECT_TRUE(j["z"].contains("rmse") && j["z"].contains("max") &&
              j["z"].contains("start_end_height_m"));
  EXPECT_NEAR(j["path_length_m"].get<double>(), 302, 5);
  EXPECT_TRUE(fs::exists(dir / "plots/trajectory_top.png"));
  // Bad inputs: named, non-zero exit.
  writeFileAtomic(dir / "bad.tum", "1.0 2.0 3.0\n");
  auto r = runCmd(bin("gcslam") + " eval --gt " + (dir / "gt.tum").string() + " --est " +
                  (dir / "bad.tum").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("bad.tum"), std::string::npos) << r.output;
  r = runCmd(bin("gcslam") + " eval --gt " + (dir / "gt.tum").string() + " --est " +
             (dir / "est.tum").string() + " --max-dt 0.001");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("matched the ground truth"), std::string::npos) << r.output;
  // A report of the run folder and this evaluation's plots.
  const fs::path run_dir = dir / "run";
  fs::create_directories(run_dir);
  fs::copy_file(dir / "m.json", run_dir / "metrics.json");
  const auto rep = runGcslam("report " + run_dir.string() + " -o " + (dir / "report.md").string());
  EXPECT_NE(readFile(dir / "report.md").find("| run |"), std::string::npos);
}

TEST(Sim, RunOnASimulatedInputIsDeterministicAndWritesItsGroundTruth) {
  const fs::path dir = freshDir("sim_run");
  const std::string cfg = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";
  for (const char* out : {"a", "b"})
    runGcslam("run --no-progress --config " + cfg + " --input 'sim:demo?seed=5&duration=10' --out " +
              (dir / out).string());
  // The whole stack (odometry, gravity, graph with its worker thread) twice, the same outputs.
  for (const char* f : {"status.json", "gt.tum", "config_used.yaml", "trajectory.tum", "pose.tum", "metrics.json"}) {
    ASSERT_TRUE(fs::exists(dir / "a" / f) && fs::exists(dir / "b" / f)) << f;
    EXPECT_EQ(readFile(dir / "a" / f), readFile(dir / "b" / f)) << f;
  }
  EXPECT_EQ(readTum(dir / "a/pose.tum").size(), 100u);
  EXPECT_GE(readTum(dir / "a/trajectory.tum").size(), 8u);
  const auto st = nlohmann::json::parse(readFile(dir / "a/status.json"));
  EXPECT_EQ(st["input"]["scans"], 100);
  EXPECT_EQ(st["input"]["per_kind"]["imu"], 2001);
  // The simulator's truths are in status.json, beside the graph's estimate of the tilt.
  EXPECT_TRUE(st["input"]["truth"].contains("tilt_offset_x_rad")) << st["input"].dump();
  EXPECT_TRUE(st["modules"]["graph"]["values"].contains("tilt_offset_x_rad")) << st["modules"].dump();
  EXPECT_TRUE(st["input"]["rejected"].empty()) << st["input"]["rejected"].dump();
  EXPECT_EQ(readTum(dir / "a/gt.tum").size(), 100u);
  // A config override reaches the simulator, and a mistyped key is refused.
  runGcslam("run --no-progress --config " + cfg + " --input 'sim:demo?duration=2' --out " +
            (dir / "c").string() + " --set simulator.imu.rate_hz=400");
  EXPECT_EQ(nlohmann::json::parse(readFile(dir / "c/status.json"))["input"]["per_kind"]["imu"], 801);
  const auto r = runCmd(bin("gcslam") + " run --config " + cfg + " --input sim:demo --out " +
                        (dir / "d").string() + " --set simulator.imu.rate=400");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("unknown key 'simulator.imu.rate'"), std::string::npos) << r.output;
}

TEST(Sim, CommandLineWritesRawlogAndGroundTruth) {
  const fs::path dir = freshDir("sim_cli");
  const auto out = runGcslam("sim demo --duration 3 --no-progress -o " + (dir / "d.rawlog").string());
  EXPECT_NE(out.find("30 scans"), std::string::npos) << out;
  EXPECT_EQ(readTum(dir / "d.gt.tum").size(), 30u);
  EXPECT_GT(readTum(dir / "d.gt_imu.tum").size(), 590u);
  io::RawlogReader reader(dir / "d.rawlog");
  int scans = 0;
  while (auto e = reader.next())
    if (std::holds_alternative<LidarScan>(*e)) ++scans;
  EXPECT_EQ(scans, 30);
  const auto gt_only = runGcslam("sim park --gt-only -o " + (dir / "park.gt.tum").string());
  EXPECT_NE(gt_only.find("0.00 m from the start"), std::string::npos) << gt_only;
  EXPECT_GE(pathLength(readTum(dir / "park.gt.tum")), 3000);
}

TEST(Run, ARecordedFrontEndFeedsTheBackEndAlone) {
  // The whole stack once, its front-end recorded; then gravity and graph alone over the log:
  // the same optimised trajectory and corrected poses, to the last digit.
  const fs::path dir = freshDir("replay_backend");
  const std::string cfg = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";
  const std::string input = " --input 'sim:demo?seed=3&duration=12'";
  runGcslam("run --no-progress --config " + cfg + input + " --out " + (dir / "whole").string() + " --record " +
            (dir / "front.lcmlog").string() + " --record-channels 'GCSLAM_(IMU|GPS|WHEEL|ODOMETRY|KEYFRAME)'");
  ASSERT_TRUE(fs::exists(dir / "front.lcmlog"));
  const std::string out = runGcslam("run --no-progress --config " + cfg + " --input " + (dir / "front.lcmlog").string() +
                                    " --modules gravity,graph --out " + (dir / "back").string());
  EXPECT_NE(out.find("poses from path"), std::string::npos) << out;
  for (const char* f : {"trajectory.tum", "pose.tum"}) {
    ASSERT_TRUE(fs::exists(dir / "back" / f)) << f;
    EXPECT_EQ(readFile(dir / "whole" / f), readFile(dir / "back" / f)) << f;
  }
  const auto st = nlohmann::json::parse(readFile(dir / "back/status.json"));
  EXPECT_GT(st["input"]["per_kind"]["odometry:GCSLAM_ODOMETRY"].get<int>(), 100) << st["input"].dump();
  EXPECT_GT(st["input"]["per_kind"]["odometry:GCSLAM_KEYFRAME"].get<int>(), 5) << st["input"].dump();
}

TEST(Run, TheTiltOffsetBlockFindsTheSimulatorsSensorErrors) {
  // The first 300 s (550 m) of the park, seed 2: an accelerometer bias and a LiDAR-IMU rotation
  // error that together tilt the measured up by (-3.68, -0.52) mrad in the body frame
  // (status.json's input.truth). The front-end once, recorded; the back-end with and without
  // the tilt-offset block. These figures differ between machines with the same code and seed
  // (the simulator's ray casting, Embree, picks its kernels by the CPU). Measured: the estimate
  // (-3.82, -0.25) mrad, sigma 0.87 mrad, the worst height error (aligned at the first position
  // and yaw) 0.105 m with the block and 0.226 m without on the machine that wrote the test;
  // (-3.99, -0.10) mrad, 0.181 m and 0.236 m on an AMD EPYC with AVX2 (2026-12-20). What the
  // block must do on any machine: find the tilt within 3 sigma, and lower the worst height error.
  const fs::path dir = freshDir("tilt_offset");
  const std::string cfg = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_park.yaml";
  runGcslam("run --no-progress --config " + cfg + " --input 'sim:park?seed=2&duration=300' --modules odometry --out " +
            (dir / "odo").string() + " --record " + (dir / "front.lcmlog").string() +
            " --record-channels 'GCSLAM_(IMU|GPS|WHEEL|ODOMETRY|KEYFRAME)'");
  auto worstHeight = [&](const std::string& name, const std::string& extra) {
    runGcslam("run --no-progress --config " + cfg + " --input " + (dir / "front.lcmlog").string() +
              " --modules gravity,graph --set graph.gps=false " + extra + " --out " + (dir / name).string());
    runGcslam("eval --gt " + (dir / "odo/gt.tum").string() + " --est " + (dir / name / "trajectory.tum").string() +
              " --align origin-yaw --json " + (dir / name / "origin_yaw.json").string());
    return nlohmann::json::parse(readFile(dir / name / "origin_yaw.json"))["z"]["max"].get<double>();
  };
  const double with_block = worstHeight("on", ""), without = worstHeight("off", "--set graph.tilt_offset=false");
  const auto truth = nlohmann::json::parse(readFile(dir / "odo/status.json"))["input"]["truth"];
  const auto est = nlohmann::json::parse(readFile(dir / "on/status.json"))["modules"]["graph"]["values"];
  EXPECT_EQ(est["tilt_offset_observed"].get<double>(), 1.0) << est.dump();
  for (const char* axis : {"x", "y"}) {
    const double t = truth[std::string("tilt_offset_") + axis + "_rad"].get<double>();
    const double e = est[std::string("tilt_offset_") + axis + "_rad"].get<double>();
    const double s = est[std::string("tilt_offset_sigma_") + axis + "_rad"].get<double>();
    std::printf("tilt offset %s: estimate %.3f +- %.3f mrad, truth %.3f mrad\n", axis, 1e3 * e, 1e3 * s, 1e3 * t);
    EXPECT_LT(std::abs(e - t), 3 * s) << axis;
    EXPECT_LT(s, 1.2e-3) << axis;
  }
  std::printf("worst height error: %.3f m with the block, %.3f m without\n", with_block, without);
  EXPECT_LT(with_block, without);
}

TEST(Run, LoopsCloseTheDemoLoopAndASecondSessionKnowsItsPlaces) {
  // The demo's 105 m loop ends where it started: the way back is found by the descriptor or by
  // proximity, verified and added to the graph. A second run over the first 20 s again (the
  // simulated world is its seed's) loads the first run's place database and recognises its
  // places.
  const fs::path dir = freshDir("loops_sessions");
  const std::string cfg = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";
  runGcslam("run --no-progress --config " + cfg + " --input 'sim:demo?seed=2' --set graph.gps=false --out " +
            (dir / "first").string());
  const auto st = nlohmann::json::parse(readFile(dir / "first/status.json"))["modules"];
  ASSERT_TRUE(fs::exists(dir / "first/scancontext.bin"));
  const double loops = st["scancontext"]["values"]["loops"].get<double>();
  EXPECT_GE(loops, 3) << st["scancontext"].dump();
  EXPECT_EQ(st["graph"]["values"]["loops_added"].get<double>() + st["graph"]["values"]["loops_rejected"].get<double>(),
            loops) << st["graph"].dump();
  EXPECT_EQ(st["graph"]["values"]["loops_retracted"].get<double>(), 0) << st["graph"].dump();
  EXPECT_NE(readFile(dir / "first/loop_attempts.csv").find(",1,1,"), std::string::npos);  // converged, accepted

  runGcslam("run --no-progress --config " + cfg + " --input 'sim:demo?seed=2&duration=20' --set graph.gps=false --set " +
            "scancontext.load_path=" + (dir / "first/scancontext.bin").string() + " --out " + (dir / "second").string());
  const auto st2 = nlohmann::json::parse(readFile(dir / "second/status.json"))["modules"]["scancontext"]["values"];
  EXPECT_EQ(st2["earlier_sessions"].get<double>(), 1);
  // Most keyframes of the second run are places of the first.
  EXPECT_GT(st2["earlier_session_places"].get<double>(), 0.5 * st2["keyframes"].get<double>()) << st2.dump();

  // A corrupt database is refused before the run, naming the file.
  std::ofstream(dir / "bad.bin") << "not a database";
  const auto r = runCmd(bin("gcslam") + " run --no-progress --config " + cfg + " --input 'sim:demo?duration=5' --set " +
                        "scancontext.load_path=" + (dir / "bad.bin").string() + " --out " + (dir / "third").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("bad.bin"), std::string::npos) << r.output;
}

TEST(Run, TheDemoMapsLieOnTheTrueWorldAndReexportTheSame) {
  // The whole stack on the demo (a seed the tuning never saw): map.pcd and map.bt at the
  // corrected poses, measured against the simulated world in metrics.json; gcslam map re-exports
  // them from the keyframe store, gcslam eval-map measures them again.
  const fs::path dir = freshDir("maps");
  const std::string cfg = std::string(GCSLAM_SOURCE_DIR) + "/configs/sim_demo.yaml";
  const fs::path run = dir / "run";
  runGcslam("run --no-progress --config " + cfg + " --input 'sim:demo?seed=3' --out " + run.string());
  for (const char* f : {"map.pcd", "map.bt", "keyframes/poses.csv", "plots/map_top.png", "plots/map_side.png"})
    EXPECT_TRUE(fs::exists(run / f)) << f;
  const auto m = nlohmann::json::parse(readFile(run / "metrics.json"))["map"];
  const auto& d = m["point_map"]["distance"];
  std::printf("map.pcd: median %.3f m, p95 %.3f m; map.bt: %.1f %% within one voxel\n", d["median_m"].get<double>(),
              d["p95_m"].get<double>(), 100 * m["octomap"]["within_one_voxel"].get<double>());
  EXPECT_LT(d["median_m"].get<double>(), 0.05) << m.dump();
  EXPECT_LT(d["p95_m"].get<double>(), 0.15) << m.dump();
  // Measured 94.8 % on this seed (99.1 % on seed 1): stray voxels beyond the 12 m of carved free
  // space are never cleared. Wrong poses score far worse (the unit test: a 0.8 m drift puts the
  // point map's median above 0.25 m).
  EXPECT_GT(m["octomap"]["within_one_voxel"].get<double>(), 0.90) << m.dump();
  const auto st = nlohmann::json::parse(readFile(run / "status.json"))["modules"]["mapping"]["values"];
  EXPECT_GT(st["keyframes"].get<double>(), 50) << st.dump();
  EXPECT_GT(st["octomap_published"].get<double>(), 10) << st.dump();

  // Re-exported at the run's own resolution: the same files, byte for byte.
  runGcslam("map --run " + run.string() + " --out " + (dir / "again.pcd").string());
  runGcslam("map --run " + run.string() + " --out " + (dir / "again.bt").string());
  EXPECT_TRUE(readFile(run / "map.pcd") == readFile(dir / "again.pcd"));
  EXPECT_TRUE(readFile(run / "map.bt") == readFile(dir / "again.bt"));
  // Another resolution and format.
  const auto coarse = runGcslam("map --run " + run.string() + " --voxel 0.4 --out " + (dir / "coarse.ply").string());
  EXPECT_NE(coarse.find("voxel 0.40 m"), std::string::npos) << coarse;
  EXPECT_LT(fs::file_size(dir / "coarse.ply"), fs::file_size(run / "map.pcd"));
  // eval-map gives what the run wrote.
  runGcslam("eval-map --world 'sim:demo?seed=3' --map " + run.string() + " --json " + (dir / "e.json").string());
  EXPECT_EQ(nlohmann::json::parse(readFile(dir / "e.json"))["point_map"]["distance"]["median_m"], d["median_m"]);
  // A folder without keyframes is named in the error.
  fs::create_directories(dir / "empty");
  const auto bad = runCmd(bin("gcslam") + " map --run " + (dir / "empty").string() + " --out " + (dir / "x.pcd").string());
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("empty/keyframes"), std::string::npos) << bad.output;
}
