// gcslam: the stack's command line. Subcommands: run, import, sim, launch, eval, report.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <sstream>

#include "gcslam/common/config.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "gcslam/eval/plots.hpp"
#include "gcslam/eval/report.hpp"
#include <nlohmann/json.hpp>
#include "gcslam/io/import.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/io/rosbag.hpp"
#include "gcslam/runtime/input.hpp"
#include "gcslam/runtime/launch.hpp"
#include "gcslam/runtime/runner.hpp"
#include "gcslam/simulator/simulator.hpp"

namespace fs = std::filesystem;
using namespace gcslam;

namespace {

fs::path selfDir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : exe.parent_path();
}

Eigen::Isometry3d parseExtrinsic(const std::string& text) {
  std::istringstream ss(text);
  std::vector<double> v;
  for (double d; ss >> d;) {
    v.push_back(d);
    if (ss.peek() == ',') ss.ignore();
  }
  if (v.size() != 7)
    throw std::invalid_argument("--T-body-lidar wants 7 numbers 'x y z qw qx qy qz', got '" +
                                text + "'");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  T.linear() = Eigen::Quaterniond(v[3], v[4], v[5], v[6]).normalized().toRotationMatrix();
  return T;
}

void printImport(const io::ImportSummary& s) {
  std::printf("wrote %s: %lld scans (%lld points), %lld IMU, %lld GPS, %lld wheel\n",
              s.rawlog.c_str(), static_cast<long long>(s.scans), static_cast<long long>(s.points),
              static_cast<long long>(s.imu), static_cast<long long>(s.gps),
              static_cast<long long>(s.wheel));
  if (!s.reference.empty()) std::printf("reference trajectory: %s\n", s.reference.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"GC-SLAM: LiDAR-inertial SLAM with a gravity constraint"};
  app.require_subcommand(1);

  runtime::RunOptions run;
  std::string modules;
  auto* run_cmd = app.add_subcommand("run", "run the stack offline, deterministically");
  run_cmd->add_option("--config", run.config, "YAML config")->required()->check(CLI::ExistingFile);
  run_cmd->add_option("--input", run.input, "rawlog, LCM log or KITTI raw drive folder")->required();
  run_cmd->add_option("--out", run.out_dir, "output directory")->required();
  run_cmd->add_option("--set", run.overrides, "override a config value, key=value (repeatable)");
  auto* run_mod = run_cmd->add_option("--modules", modules, "comma-separated modules, overrides the config's list");
  run_cmd->add_flag("!--no-progress", run.progress, "no progress output");
  run_cmd->add_option("--gt", run.gt, "ground truth (TUM or KITTI): writes metrics.json and plots")
      ->check(CLI::ExistingFile);

  std::string gt_path, est_path, align = "se3", segments, json_out, plots_dir, rpe_unit = "frames";
  eval::EvalOptions eval_opts;
  auto* eval_cmd = app.add_subcommand("eval", "compare a trajectory with ground truth");
  eval_cmd->add_option("--gt", gt_path, "ground truth, TUM or KITTI")->required()->check(CLI::ExistingFile);
  eval_cmd->add_option("--est", est_path, "estimate, TUM or KITTI")->required()->check(CLI::ExistingFile);
  eval_cmd->add_option("--align", align, "se3 (default), sim3, origin or none")->capture_default_str();
  eval_cmd->add_option("--segments", segments, "KITTI segment lengths in m, e.g. 50,100 (default 100,...,800)");
  eval_cmd->add_option("--max-dt", eval_opts.max_dt_s, "TUM association tolerance [s]")->capture_default_str();
  eval_cmd->add_option("--rpe-delta", eval_opts.rpe.delta, "RPE pair spacing")->capture_default_str();
  eval_cmd->add_option("--rpe-unit", rpe_unit, "frames or m")->capture_default_str();
  eval_cmd->add_option("--up", eval_opts.up_axis, "vertical axis of the world frame: z, or -y for KITTI odometry ground truth (camera frame)")->capture_default_str();
  eval_cmd->add_option("--json", json_out, "write the metrics as JSON");
  eval_cmd->add_option("--plots", plots_dir, "write PNG plots into this folder");

  eval::ReportOptions report;
  std::vector<std::string> variants;
  auto* report_cmd = app.add_subcommand("report", "markdown report of one or several runs");
  report_cmd->add_option("runs", report.runs, "run folders (gcslam run --out)");
  report_cmd->add_option("--variant", variants, "NAME=DIR1,DIR2,... one run per seed (repeatable)");
  report_cmd->add_option("-o,--output", report.output, "report file")->capture_default_str();

  auto* import_cmd = app.add_subcommand("import", "convert a dataset into a rawlog");
  import_cmd->require_subcommand(1);
  std::string kitti_dir, kitti_out;
  auto* kitti_cmd = import_cmd->add_subcommand("kitti", "KITTI raw drive (velodyne + oxts)");
  kitti_cmd->add_option("drive_dir", kitti_dir, "the <date>_drive_NNNN_sync folder")->required();
  kitti_cmd->add_option("-o,--output", kitti_out, "output rawlog")->required();
  double kitti_vertical = io::kKittiVerticalCorrectionDeg;
  kitti_cmd->add_option("--vertical-correction-deg", kitti_vertical,
                        "raise every point by this elevation (KITTI's known 0.205 deg offset; 0 = as stored)")
      ->capture_default_str();
  std::string bag, bag_out, extrinsic;
  io::RosbagTopics topics;
  auto* bag_cmd = import_cmd->add_subcommand("rosbag", "ROS1 bag (PointCloud2, Imu, NavSatFix, Odometry)");
  bag_cmd->add_option("bag", bag, "the .bag file")->required();
  bag_cmd->add_option("-o,--output", bag_out, "output rawlog")->required();
  bag_cmd->add_option("--lidar", topics.lidar, "sensor_msgs/PointCloud2 topic")->required();
  bag_cmd->add_option("--imu", topics.imu, "sensor_msgs/Imu topic")->required();
  bag_cmd->add_option("--gps", topics.gps, "sensor_msgs/NavSatFix topic");
  bag_cmd->add_option("--odom", topics.odom, "nav_msgs/Odometry topic (wheel odometry)");
  bag_cmd->add_option("--T-body-lidar", extrinsic, "LiDAR extrinsic 'x y z qw qx qy qz' (default identity)");
  bool import_progress = true;
  kitti_cmd->add_flag("!--no-progress", import_progress, "no progress output");
  bag_cmd->add_flag("!--no-progress", import_progress, "no progress output");

  std::string sim_scenario, sim_out, sim_config;
  std::vector<std::string> sim_sets;
  int64_t sim_seed = -1;
  double sim_duration = -1;
  bool sim_gt_only = false, sim_progress = true;
  auto* sim_cmd = app.add_subcommand("sim", "simulate a scenario into a rawlog and its ground truth");
  sim_cmd->add_option("scenario", sim_scenario, "park, farm, urban or demo")->required();
  sim_cmd->add_option("-o,--output", sim_out, "OUT.rawlog (with --gt-only: OUT.gt.tum)")->required();
  sim_cmd->add_option("--config", sim_config, "config whose `simulator` section overrides the scenario");
  sim_cmd->add_option("--set", sim_sets, "override a value, e.g. simulator.imu.rate_hz=400");
  sim_cmd->add_option("--seed", sim_seed, "random seed (default: the scenario's)");
  sim_cmd->add_option("--duration", sim_duration, "seconds to simulate (default: the whole route)");
  sim_cmd->add_flag("--gt-only", sim_gt_only, "write only the ground-truth route (no sensors), in seconds");
  sim_cmd->add_flag("!--no-progress", sim_progress, "no progress output");

  runtime::LaunchOptions launch;
  std::string launch_modules;
  auto* launch_cmd = app.add_subcommand("launch", "run every module as its own process on udpm://");
  launch_cmd->add_option("--config", launch.config, "YAML config")->required()->check(CLI::ExistingFile);
  launch_cmd->add_option("--replay", launch.replay, "LCM log to replay with lcm-logplayer");
  launch_cmd->add_option("--input", launch.input, "rawlog or KITTI drive to publish with gcslam-player");
  launch_cmd->add_option("--speed", launch.speed, "replay/player speed (player: 0 = as fast as possible)")->capture_default_str();
  launch_cmd->add_flag("--record", launch.record, "record every channel into <logs>/<run>/run.lcmlog");
  launch_cmd->add_option("--lcm-url", launch.lcm_url, "LCM URL (default: runtime.lcm_url)");
  launch_cmd->add_option("--logs-dir", launch.logs_dir, "where run folders go")->capture_default_str();
  launch_cmd->add_option("--run-name", launch.run_name, "run folder name (default: local time)");
  launch_cmd->add_option("--linger", launch.linger_s, "seconds to keep running after the source ends")->capture_default_str();
  launch_cmd->add_option("--set", launch.overrides, "override a config value, key=value");
  auto* launch_mod = launch_cmd->add_option("--modules", launch_modules, "comma-separated modules");

  CLI11_PARSE(app, argc, argv);
  try {
    if (*run_cmd) {
      run.modules_given = run_mod->count() > 0;
      run.modules = runtime::splitList(modules);
      const auto s = runtime::runOffline(run);
      std::printf("gcslam run: %lld input messages, %lld scans\n",
                  static_cast<long long>(s.messages_in), static_cast<long long>(s.scans));
      std::printf("results in %s: config_used.yaml, status.json, timing.csv, resources.json",
                  run.out_dir.c_str());
      if (s.gt_written) std::printf(", gt.tum");
      if (s.metrics_written) std::printf(", metrics.json");
      std::printf(", plots/");
      if (!s.trajectory_source.empty())
        std::printf(", trajectory.tum and trajectory_kitti.txt (%lld poses from %s)",
                    static_cast<long long>(s.trajectory_poses), s.trajectory_source.c_str());
      std::printf("\n");
      return 0;
    }
    if (*sim_cmd) {
      auto cfg = sim_config.empty() ? config::Config() : config::Config::fromFile(sim_config);
      for (const auto& kv : sim_sets) cfg.applyOverride(kv);
      auto p = sim::ScenarioParams::fromYaml(cfg.section("simulator"), sim_scenario);
      if (sim_seed >= 0) p.seed = static_cast<uint32_t>(sim_seed);
      if (sim_duration >= 0) p.duration_s = sim_duration;
      sim::Simulator simulator(p);
      const auto gt = simulator.groundTruthAtScans();
      const double closure = gt.empty() ? 0 : (gt.back().T.translation() - gt.front().T.translation()).norm();
      std::printf("%s: %.1f m of route simulated over %.1f s, %lld scans; end %.2f m from the start\n",
                  simulator.describe().c_str(), pathLength(gt), simulator.duration(),
                  static_cast<long long>(simulator.totalScans()), closure);
      auto imuPath = [](fs::path p) {
        std::string s = p.string();
        const std::string suffix = ".gt.tum";
        if (s.size() > suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0)
          s.resize(s.size() - suffix.size());
        else if (p.extension() == ".tum")
          s.resize(s.size() - 4);
        return fs::path(s + ".gt_imu.tum");
      };
      if (sim_gt_only) {
        writeTum(sim_out, gt);
        writeTum(imuPath(sim_out), simulator.groundTruthAtImuRate());
        std::printf("ground truth: %s (every scan), %s (IMU rate)\n", sim_out.c_str(), imuPath(sim_out).c_str());
        return 0;
      }
      runtime::Progress progress("gcslam sim " + sim_scenario, simulator.totalScans());
      auto s = io::writeRawlog(simulator, sim_out, [&](int64_t n, double f) {
        if (sim_progress) progress.update(n, f);
      });
      if (sim_progress) progress.finish(s.scans);
      s.reference = io::referencePathFor(sim_out);
      writeTum(s.reference, gt);
      writeTum(imuPath(s.reference), simulator.groundTruthAtImuRate());
      printImport(s);
      return 0;
    }
    if (*eval_cmd) {
      eval_opts.align = eval::parseAlign(align);
      if (rpe_unit == "m") eval_opts.rpe.unit = eval::DeltaUnit::Meters;
      else if (rpe_unit != "frames") throw std::invalid_argument("--rpe-unit must be frames or m");
      if (!segments.empty()) {
        eval_opts.segments.clear();
        for (const auto& v : runtime::splitList(segments)) {
          const double len = config::parseDouble(v, "--segments");
          if (len <= 0) throw std::invalid_argument("--segments: lengths must be positive");
          eval_opts.segments.push_back(len);
        }
      }
      const auto e = eval::evaluateFiles(gt_path, est_path, eval_opts);
      std::printf("%s", eval::toTable(e).c_str());
      if (!json_out.empty()) writeFileAtomic(json_out, eval::toJson(e).dump(2) + "\n");
      if (!plots_dir.empty())
        for (const auto& p : eval::writeTrajectoryPlots(e, plots_dir, fs::path(est_path).stem().string()))
          std::printf("plot: %s\n", p.c_str());
      return 0;
    }
    if (*report_cmd) {
      for (const auto& v : variants) report.variants.push_back(eval::parseVariant(v));
      const int n = eval::writeReport(report);
      std::printf("wrote %s (%d runs)\n", report.output.c_str(), n);
      return 0;
    }
    if (*kitti_cmd) {
      io::KittiSource src(kitti_dir, kitti_vertical);
      runtime::Progress progress("gcslam import kitti", src.totalScans());
      auto s = io::writeRawlog(src, kitti_out, [&](int64_t n, double f) {
        if (import_progress) progress.update(n, f);
      });
      if (import_progress) progress.finish(s.scans);
      const auto ref = src.drive().referenceTrajectory();
      if (!ref.empty()) {
        s.reference = io::referencePathFor(kitti_out);
        writeTum(s.reference, ref);
        std::printf("reference path length %.1f m over %zu OXTS poses\n", pathLength(ref), ref.size());
      }
      printImport(s);
      return 0;
    }
    if (*bag_cmd) {
      const Eigen::Isometry3d T = extrinsic.empty() ? Eigen::Isometry3d::Identity() : parseExtrinsic(extrinsic);
      io::RosbagSource src(bag, topics, T);
      runtime::Progress progress("gcslam import rosbag", src.totalScans());
      const auto s = io::writeRawlog(src, bag_out, [&](int64_t n, double f) {
        if (import_progress) progress.update(n, f);
      });
      if (import_progress) progress.finish(s.scans);
      if (src.scansWithoutTime() > 0)
        std::fprintf(stderr, "warning: %lld scans had no per-point time field (time 0 for every point)\n",
                     static_cast<long long>(src.scansWithoutTime()));
      printImport(s);
      return 0;
    }
    if (*launch_cmd) {
      launch.modules_given = launch_mod->count() > 0;
      launch.modules = runtime::splitList(launch_modules);
      launch.bin_dir = selfDir();
      return runtime::launch(launch);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam: %s\n", e.what());
    return 1;
  }
  return 0;
}
