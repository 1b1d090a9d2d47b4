// gcslam: the stack's command line. Subcommands: run, import, sim, launch, eval, report, map,
// eval-map, spy, view. Each
// one is set up by its own add*() function, which returns what runs it once parsed.
#include <CLI/CLI.hpp>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <optional>
#include <cstring>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/checkpoint.hpp"
#include "gcslam/common/cli.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/stop.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/common/validate.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "gcslam/eval/plots.hpp"
#include "gcslam/eval/report.hpp"
#include "gcslam/io/import.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/io/ros2bag.hpp"
#include "gcslam/io/rosbag.hpp"
#include "gcslam/mapping/map_files.hpp"
#include "gcslam/mapping/mapper.hpp"
#include "gcslam/runtime/input.hpp"
#include "gcslam/runtime/launch.hpp"
#include "gcslam/runtime/map_eval.hpp"
#include "gcslam/runtime/merge.hpp"
#include "gcslam/runtime/runner.hpp"
#include "gcslam/simulator/simulator.hpp"

namespace fs = std::filesystem;
using namespace gcslam;

namespace {

/// A subcommand and what runs it (returns the exit code) once the command line is parsed.
struct Command {
  CLI::App* app;
  std::function<int()> run;
};

fs::path selfDir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : exe.parent_path();
}

/// Prints where the input was damaged; the exit code: kExitPartial if it was, else 0.
int partialExit(const std::vector<InputDamage>& damage, const char* what_was_kept) {
  if (damage.empty()) return 0;
  for (const auto& d : damage) std::fprintf(stderr, "gcslam: input damaged: %s\n", d.describe().c_str());
  std::fprintf(stderr, "gcslam: partial: %s (exit code %d)\n", what_was_kept, kExitPartial);
  return kExitPartial;
}

void printImport(const io::ImportSummary& s) {
  std::printf("wrote %s: %lld scans (%lld points), %lld IMU, %lld GPS, %lld wheel\n",
              s.rawlog.c_str(), static_cast<long long>(s.scans), static_cast<long long>(s.points),
              static_cast<long long>(s.imu), static_cast<long long>(s.gps),
              static_cast<long long>(s.wheel));
  if (!s.reference.empty()) std::printf("reference trajectory: %s\n", s.reference.c_str());
}

/// `gcslam import rosbag BAG --list`: the storage, then one line per topic and the total.
void printBagListing(const io::BagListing& l) {
  std::printf("%s\n", l.storage.c_str());
  size_t width = 5;
  for (const auto& t : l.topics) width = std::max(width, t.name.size());
  int64_t total = 0;
  for (const auto& t : l.topics) {
    std::printf("  %-*s  %-40s %10s\n", static_cast<int>(width), t.name.c_str(), t.type.c_str(),
                t.messages < 0 ? "?" : std::to_string(t.messages).c_str());
    total += std::max<int64_t>(0, t.messages);
  }
  std::printf("  %-*s  %-40s %10lld\n", static_cast<int>(width), "total", "", static_cast<long long>(total));
}

/// `--modules a,b`: overrides the config's list when given (even empty).
struct ModulesOption {
  std::string list;
  CLI::Option* option = nullptr;
  void addTo(CLI::App* cmd, const std::string& help) { option = cmd->add_option("--modules", list, help); }
  bool given() const { return option->count() > 0; }
  std::vector<std::string> names() const { return gcslam::lcm::splitList(list); }
};

/// --map DIR and --map-mode M (gcslam run, gcslam launch): the config's runtime.map and
/// runtime.map_mode, appended to the --set overrides so that config_used.yaml (and a resumed
/// run) has them.
struct MapOption {
  std::string dir, mode;
  CLI::Option* option = nullptr;
  void addTo(CLI::App* cmd) {
    option = cmd->add_option("--map", dir, "a finished run folder to come back to: the session is placed in its map "
                                           "(runtime.map)")
                 ->check(CLI::ExistingDirectory);
    cmd->add_option("--map-mode", mode,
                    "localise: the map is fixed and the session placed in its frame; extend: the same, then the "
                    "session and the map merged into OUT/extended (runtime.map_mode, default localise)")
        ->needs(option);
  }
  void appendTo(std::vector<std::string>& overrides) const {
    if (!dir.empty()) overrides.push_back("runtime.map=" + fs::absolute(dir).lexically_normal().string());
    if (!mode.empty()) overrides.push_back("runtime.map_mode=" + mode);
  }
};

Command addRun(CLI::App& app) {
  struct Args {
    runtime::RunOptions run;
    ModulesOption modules;
    MapOption map;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("run", "run the stack offline, deterministically");
  // --config, --input and --out are required unless --resume, which takes them from the run.
  auto* config = cmd->add_option("--config", a->run.config, "YAML config")->check(CLI::ExistingFile);
  auto* input = cmd->add_option("--input", a->run.input, "rawlog, LCM log or KITTI raw drive folder");
  auto* out = cmd->add_option("--out", a->run.out_dir, "output directory");
  auto* sets = cmd->add_option("--set", a->run.overrides, "override a config value, key=value (repeatable)");
  a->modules.addTo(cmd, "comma-separated modules, overrides the config's list");
  a->map.addTo(cmd);
  cmd->add_flag("!--no-progress", a->run.progress, "no progress output");
  auto* gt = cmd->add_option("--gt", a->run.gt, "ground truth (TUM or KITTI): writes metrics.json and plots")
                 ->check(CLI::ExistingFile);
  auto* record = cmd->add_option("--record", a->run.record,
                                 "record every message of the run (inputs and modules' outputs) into this LCM log");
  auto* record_channels =
      cmd->add_option("--record-channels", a->run.record_channels,
                      "the channels --record keeps, as a regex (e.g. 'GCSLAM_(IMU|GPS|ODOMETRY|KEYFRAME)')")
          ->capture_default_str();
  auto* no_checkpoint = cmd->add_flag("!--no-checkpoint", a->run.checkpoint,
                                      "keep no checkpoint in OUT/checkpoint (a killed run then cannot be resumed)");
  cmd->add_option("--checkpoint-period", a->run.checkpoint_period_s,
                  "seconds of processing between two checkpoints of the run's state")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  auto* fresh = cmd->add_flag("--fresh", a->run.fresh,
                              "discard the checkpoint of an unfinished run in OUT and start afresh");
  auto* resume = cmd->add_option("--resume", a->run.resume,
                                 "continue the run in RUN (its OUT), killed or stopped, from its checkpoint: "
                                 "the same config, input and options, the same outputs as a run never stopped")
                     ->check(CLI::ExistingDirectory);
  for (auto* o : {config, input, out, sets, a->modules.option, gt, record, record_channels, no_checkpoint, fresh, a->map.option})
    resume->excludes(o);
  return {cmd, [a, config, input, out] {
            if (a->run.resume.empty()) {
              for (auto* o : {config, input, out})
                if (o->count() == 0) throw CLI::RequiredError(o->get_name() + " is required (or --resume RUN)");
            } else {
              a->run.out_dir = a->run.resume;
            }
            a->run.modules_given = a->modules.given();
            a->run.modules = a->modules.names();
            a->map.appendTo(a->run.overrides);
            // Ctrl-C or SIGTERM: stop reading, finish, write every output (exit 3); a second one aborts.
            stop::onSignals();
            a->run.stop = stop::requested;
            a->run.stop_reason = [] { return std::string(stop::signalName(stop::signalNumber())); };
            const auto s = runtime::runOffline(a->run);
            std::printf("gcslam run: %lld input messages, %lld scans\n",
                        static_cast<long long>(s.messages_in), static_cast<long long>(s.scans));
            std::printf("results in %s: config_used.yaml, status.json, timing.csv, resources.json",
                        a->run.out_dir.c_str());
            if (s.gt_written) std::printf(", gt.tum");
            if (s.pose_file_written) std::printf(", pose.tum");
            if (s.odometry_file_written) std::printf(", odometry.tum");
            if (s.gps_file_written) std::printf(", gps.csv");
            if (s.metrics_written) std::printf(", metrics.json");
            std::printf(", plots/");
            if (!s.trajectory_source.empty())
              std::printf(", trajectory.tum and trajectory_kitti.txt (%lld poses from %s)",
                          static_cast<long long>(s.trajectory_poses), s.trajectory_source.c_str());
            std::printf("\n");
            if (s.recorded >= 0)
              std::printf("recorded %lld messages into %s\n", static_cast<long long>(s.recorded), a->run.record.c_str());
            if (!s.stopped.empty()) {
              std::fprintf(stderr, "gcslam: partial: stopped by %s; the outputs hold what was read (exit code %d)\n",
                           s.stopped.c_str(), kExitPartial);
              if (s.resumable)
                std::fprintf(stderr, "gcslam: its checkpoint is kept: gcslam run --resume %s continues it\n",
                             a->run.out_dir.c_str());
              partialExit(s.damage, "the outputs were written from every record read intact");
              return kExitPartial;
            }
            return partialExit(s.damage, "the outputs were written from every record read intact");
          }};
}

Command addSim(CLI::App& app) {
  struct Args {
    std::string scenario, out, config;
    std::vector<std::string> sets;
    int64_t seed = -1, world_seed = -1;
    double duration = -1, start = 0;
    int day = 0;
    CLI::Option *duration_opt = nullptr, *start_opt = nullptr;
    bool gt_only = false, progress = true;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("sim", "simulate a scenario into a rawlog and its ground truth");
  cmd->add_option("scenario", a->scenario, "park, farm, urban or demo")->required();
  cmd->add_option("-o,--output", a->out, "OUT.rawlog (with --gt-only: OUT.gt.tum)")->required();
  cmd->add_option("--config", a->config, "config whose `simulator` section overrides the scenario");
  cmd->add_option("--set", a->sets, "override a value, e.g. simulator.imu.rate_hz=400");
  cmd->add_option("--seed", a->seed, "random seed (default: the scenario's)");
  a->duration_opt = cmd->add_option("--duration", a->duration, "seconds to simulate (default: the whole route)");
  cmd->get_option("--seed")->check(CLI::Range(int64_t{0}, int64_t{UINT32_MAX}));
  cmd->add_option("--world-seed", a->world_seed, "seed of the world and the route (default: --seed); sessions of one "
                                                 "world seed share the world frame")
      ->check(CLI::Range(int64_t{0}, int64_t{UINT32_MAX}));
  a->start_opt = cmd->add_option("--start", a->start, "seconds into the route where the recording starts (default 0)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--day", a->day, "recorded this many days later (the clock moved by 86,400 s a day; the world unchanged)")
      ->check(CLI::Range(0, 36500));
  cmd->add_flag("--gt-only", a->gt_only, "write only the ground-truth route (no sensors), in seconds");
  cmd->add_flag("!--no-progress", a->progress, "no progress output");
  return {cmd, [a] {
            auto cfg = a->config.empty() ? config::Config() : config::Config::fromFile(a->config);
            for (const auto& kv : a->sets) cfg.applyOverride(kv);
            auto p = sim::ScenarioParams::fromYaml(cfg.section("simulator"), a->scenario);
            if (a->seed >= 0) p.seed = static_cast<uint32_t>(a->seed);
            if (a->world_seed >= 0) p.world_seed = static_cast<uint32_t>(a->world_seed);
            if (a->start_opt->count() > 0) p.start_s = a->start;
            p.start_utime += int64_t{a->day} * 86400 * 1000000;
            if (a->duration_opt->count() > 0) {
              if (!(a->duration > 0) || !std::isfinite(a->duration))
                throw std::invalid_argument("--duration " + std::to_string(a->duration) +
                                            ": must be a positive number of seconds (leave it out for the whole route)");
              p.duration_s = a->duration;
            }
            sim::Simulator simulator(p);
            const auto gt = simulator.groundTruthAtScans();
            const double closure =
                gt.empty() ? 0 : (gt.back().T.translation() - gt.front().T.translation()).norm();
            std::printf("%s: %.1f m of route simulated over %.1f s, %lld scans; end %.2f m from the start\n",
                        simulator.describe().c_str(), pathLength(gt), simulator.duration(),
                        static_cast<long long>(simulator.totalScans()), closure);
            if (a->gt_only) {
              const fs::path imu = sim::writeGroundTruth(simulator, a->out);
              std::printf("ground truth: %s (every scan), %s (IMU rate)\n", a->out.c_str(), imu.c_str());
              return 0;
            }
            auto s = runtime::writeRawlogWithProgress(simulator, a->out, "gcslam sim " + a->scenario,
                                                      a->progress);
            s.reference = io::referencePathFor(a->out);
            sim::writeGroundTruth(simulator, s.reference);
            printImport(s);
            return partialExit(s.damage, "the rawlog holds everything simulated before the damage");
          }};
}

Command addEval(CLI::App& app) {
  struct Args {
    std::string gt, est, align = "se3", segments, json, plots, rpe_unit = "frames", in_frame_of;
    eval::EvalOptions options;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("eval", "compare a trajectory with ground truth");
  cmd->add_option("--gt", a->gt, "ground truth, TUM or KITTI")->required()->check(CLI::ExistingFile);
  cmd->add_option("--est", a->est, "estimate, TUM or KITTI")->required()->check(CLI::ExistingFile);
  cmd->add_option("--align", a->align, "se3 (default), sim3, origin (the first pose), origin-yaw (its position and yaw) or none")->capture_default_str();
  cmd->add_option("--segments", a->segments, "KITTI segment lengths in m, e.g. 50,100 (default 100,...,800)");
  cmd->add_option("--max-dt", a->options.max_dt_s, "TUM association tolerance [s]")->capture_default_str();
  cmd->add_option("--rpe-delta", a->options.rpe.delta, "RPE pair spacing")->capture_default_str();
  cmd->add_option("--rpe-unit", a->rpe_unit, "frames or m")->capture_default_str();
  cmd->add_option("--up", a->options.up_axis, "vertical axis of the world frame: z, or -y for KITTI odometry ground truth (camera frame)")->capture_default_str();
  cmd->add_option("--json", a->json, "write the metrics as JSON");
  cmd->add_option("--plots", a->plots, "write PNG plots into this folder");
  auto* in_frame = cmd->add_option("--in-frame-of", a->in_frame_of,
                                   "RUN: the estimate is in RUN's map frame (gcslam run --map RUN); it is placed by the "
                                   "fit of RUN/trajectory.tum onto RUN/gt.tum, with no fit of its own")
                       ->check(CLI::ExistingDirectory);
  cmd->get_option("--align")->excludes(in_frame);
  return {cmd, [a] {
            eval::EvalOptions o = a->options;
            o.align = eval::parseAlign(a->align);
            if (a->rpe_unit == "m") o.rpe.unit = eval::DeltaUnit::Meters;
            else if (a->rpe_unit != "frames") throw std::invalid_argument("--rpe-unit must be frames or m");
            if (!a->segments.empty()) {
              o.segments.clear();
              for (const auto& v : gcslam::lcm::splitList(a->segments)) {
                const double len = config::parseDouble(v, "--segments");
                if (len <= 0) throw std::invalid_argument("--segments: lengths must be positive");
                o.segments.push_back(len);
              }
            }
            eval::Evaluation prior;
            const auto e = a->in_frame_of.empty()
                               ? eval::evaluateFiles(a->gt, a->est, o)
                               : eval::evaluateInFrameOf(a->gt, a->est, fs::path(a->in_frame_of) / "gt.tum",
                                                         fs::path(a->in_frame_of) / "trajectory.tum", o, &prior);
            if (!a->in_frame_of.empty())
              std::printf("in the map frame of %s (its own ATE %.3f m over %lld poses)\n", a->in_frame_of.c_str(),
                          prior.ate.stats.rmse, static_cast<long long>(prior.ate.stats.n));
            std::printf("%s", eval::toTable(e).c_str());
            if (!a->json.empty()) writeFileAtomic(a->json, eval::toJson(e).dump(2) + "\n");
            if (!a->plots.empty())
              for (const auto& p : eval::writeTrajectoryPlots(e, a->plots, fs::path(a->est).stem().string()))
                std::printf("plot: %s\n", p.c_str());
            return 0;
          }};
}

Command addReport(CLI::App& app) {
  struct Args {
    eval::ReportOptions report;
    std::vector<std::string> variants;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("report", "markdown report of one or several runs");
  cmd->add_option("runs", a->report.runs, "run folders (gcslam run --out)");
  cmd->add_option("--variant", a->variants, "NAME=DIR1,DIR2,... one run per seed (repeatable)");
  cmd->add_option("-o,--output", a->report.output, "report file")->capture_default_str();
  return {cmd, [a] {
            for (const auto& v : a->variants) a->report.variants.push_back(eval::parseVariant(v));
            const int n = eval::writeReport(a->report);
            std::printf("wrote %s (%d runs)\n", a->report.output.c_str(), n);
            return 0;
          }};
}

Command addImportKitti(CLI::App& import) {
  struct Args {
    std::string drive, out;
    double vertical_deg = io::kKittiVerticalCorrectionDeg;
    bool progress = true;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = import.add_subcommand("kitti", "KITTI raw drive (velodyne + oxts)");
  cmd->add_option("drive_dir", a->drive, "the <date>_drive_NNNN_sync folder")->required();
  cmd->add_option("-o,--output", a->out, "output rawlog")->required();
  cmd->add_option("--vertical-correction-deg", a->vertical_deg,
                  "raise every point by this elevation (KITTI's known 0.205 deg offset; 0 = as stored)")
      ->capture_default_str();
  cmd->add_flag("!--no-progress", a->progress, "no progress output");
  return {cmd, [a] {
            io::KittiSource src(a->drive, a->vertical_deg);
            auto s = runtime::writeRawlogWithProgress(src, a->out, "gcslam import kitti", a->progress);
            const auto ref = src.drive().referenceTrajectory();
            if (!ref.empty()) {
              s.reference = io::referencePathFor(a->out);
              writeTum(s.reference, ref);
              std::printf("reference path length %.1f m over %zu OXTS poses\n", pathLength(ref), ref.size());
            }
            printImport(s);
            return partialExit(s.damage, "the rawlog holds every record but the damaged ones");
          }};
}

Command addImportRosbag(CLI::App& import) {
  struct Args {
    std::string bag, out, extrinsic;
    io::RosbagTopics topics;
    bool progress = true, list = false;
    uint64_t max_record_mb = 512;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = import.add_subcommand(
      "rosbag", "ROS 1 or ROS 2 bag (PointCloud2 or Livox CustomMsg, Imu, NavSatFix, Odometry), told apart by content");
  cmd->add_option("bag", a->bag, "a ROS 1 .bag, or a ROS 2 bag: its folder, its metadata.yaml, or one .db3 / .mcap")
      ->required();
  cmd->add_option("-o,--output", a->out, "output rawlog");
  cmd->add_flag("--list", a->list, "list the bag's topics with their types and message counts, and stop");
  cmd->add_option("--lidar", a->topics.lidar,
                  "sensor_msgs/PointCloud2 or livox_ros_driver2/msg/CustomMsg topic (default: the bag's only one)");
  cmd->add_option("--imu", a->topics.imu, "sensor_msgs/Imu topic (default: the bag's only one)");
  cmd->add_option("--gps", a->topics.gps, "sensor_msgs/NavSatFix topic (default: none; without --lidar and --imu, the bag's only one if any)");
  cmd->add_option("--odom", a->topics.odom, "nav_msgs/Odometry topic, as wheel odometry (default: none; without --lidar and --imu, the bag's only one if any)");
  cmd->add_option("--T-body-lidar", a->extrinsic, "LiDAR extrinsic 'x y z qw qx qy qz' (default identity)");
  cmd->add_option("--max-record-mb", a->max_record_mb, "largest message the bag may hold; larger length fields are damage")
      ->capture_default_str()
      ->check(CLI::Range(1, 65536));
  cmd->add_flag("!--no-progress", a->progress, "no progress output");
  return {cmd, [a] {
            const uint64_t max_bytes = a->max_record_mb << 20;
            if (a->list) {
              printBagListing(io::listBag(a->bag, max_bytes));
              return 0;
            }
            if (a->out.empty()) throw std::runtime_error("gcslam import rosbag: -o OUT.rawlog is required (or --list)");
            const Eigen::Isometry3d T =
                a->extrinsic.empty() ? Eigen::Isometry3d::Identity() : parseExtrinsic(a->extrinsic, "--T-body-lidar");
            const auto src = io::openBag(a->bag, a->topics, T, max_bytes);
            const auto s = runtime::writeRawlogWithProgress(*src, a->out, "gcslam import rosbag", a->progress);
            int64_t without_time = 0;
            if (const auto* r1 = dynamic_cast<const io::RosbagSource*>(src.get())) without_time = r1->scansWithoutTime();
            if (const auto* r2 = dynamic_cast<const io::Ros2BagSource*>(src.get())) without_time = r2->scansWithoutTime();
            if (without_time > 0)
              std::fprintf(stderr, "warning: %lld scans had no per-point time field (time 0 for every point)\n",
                           static_cast<long long>(without_time));
            printImport(s);
            return partialExit(s.damage, "the rawlog holds everything read before the damage");
          }};
}

Command addLaunch(CLI::App& app) {
  struct Args {
    runtime::LaunchOptions launch;
    ModulesOption modules;
    MapOption map;
    std::string drivers;
    fs::path resume;
  };
  auto a = std::make_shared<Args>();
  auto& l = a->launch;
  auto* cmd = app.add_subcommand("launch", "run every module as its own process on udpm://, supervised");
  cmd->add_option("--config", l.config, "YAML config (with --resume: default the run's config_used.yaml)")
      ->check(CLI::ExistingFile);
  auto* resume = cmd->add_option("--resume", a->resume,
                                 "continue the run folder RUN (logs/NAME) of a launch that was killed or stopped, "
                                 "from its modules' checkpoints");
  cmd->add_flag("--fresh", l.fresh, "discard the checkpoints in the run folder (--run-name) and start afresh");
  cmd->add_option("--replay", l.replay, "LCM log to replay with lcm-logplayer");
  cmd->add_option("--input", l.input, "rawlog or KITTI drive to publish with gcslam-player");
  cmd->add_option("--speed", l.speed, "replay/player speed (player: 0 = as fast as possible)")->capture_default_str();
  cmd->add_flag("--record", l.record, "record every channel into <logs>/<run>/run.lcmlog");
  cmd->add_option("--lcm-url", l.lcm_url, "LCM URL (default: runtime.lcm_url)");
  cmd->add_option("--logs-dir", l.logs_dir, "where run folders go")->capture_default_str();
  cmd->add_option("--run-name", l.run_name, "run folder name (default: local time)");
  cmd->add_option("--linger", l.linger_s, "seconds to keep running after the source ends")->capture_default_str();
  cmd->add_option("--set", l.overrides, "override a config value, key=value");
  cmd->add_option("--max-restarts", l.max_restarts, "restarts of a crashed process before the launch fails")
      ->capture_default_str();
  cmd->add_option("--stop-timeout", l.stop_timeout_s, "seconds a module may take to save its outputs after SIGINT")
      ->capture_default_str();
  auto* drivers = cmd->add_option("--drivers", a->drivers, "comma-separated drivers to start (velodyne, gps, imu, sim); overrides drivers.start");
  a->modules.addTo(cmd, "comma-separated modules, overrides the config's list");
  a->map.addTo(cmd);
  cmd->get_option("--run-name")->excludes(resume);
  cmd->get_option("--logs-dir")->excludes(resume);
  return {cmd, [a, drivers, resume] {
            if (resume->count() > 0) {
              // --resume RUN: the folder's parent holds the run folders, its name is the run's.
              const fs::path run = a->resume.lexically_normal();
              if (run.filename().empty()) throw std::runtime_error("--resume " + a->resume.string() + ": not a run folder");
              a->launch.logs_dir = run.has_parent_path() ? run.parent_path() : fs::path(".");
              a->launch.run_name = run.filename().string();
              a->launch.resume = true;
              if (a->launch.config.empty()) a->launch.config = run / "config_used.yaml";
              if (!fs::exists(a->launch.config))
                throw std::runtime_error("--resume " + a->resume.string() + ": no config_used.yaml in it; give --config");
            } else if (a->launch.config.empty()) {
              throw std::runtime_error("--config is required (or --resume RUN)");
            }
            a->launch.drivers_given = drivers->count() > 0;
            a->launch.drivers = gcslam::lcm::splitList(a->drivers);
            a->launch.modules_given = a->modules.given();
            a->launch.modules = a->modules.names();
            a->map.appendTo(a->launch.overrides);
            a->launch.bin_dir = selfDir();
            return runtime::launch(a->launch);
          }};
}

/// A finished run's config (its config_used.yaml), else an empty one: every key at its default.
config::Config runConfig(const fs::path& run_dir, const std::string& config) {
  if (!config.empty()) return config::Config::fromFile(config);
  if (fs::exists(run_dir / "config_used.yaml")) return config::Config::fromFile(run_dir / "config_used.yaml");
  return config::Config::fromText("{}", "defaults");
}

Command addMap(CLI::App& app) {
  struct Args {
    std::string run, out, config;
    std::optional<double> voxel, resolution;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("map", "re-export a finished run's map (PCD, PLY or OctoMap .bt) from its keyframes");
  cmd->add_option("--run", a->run, "the run's output folder (holds keyframes/)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--out", a->out, "output file: .pcd, .ply or .bt")->required();
  cmd->add_option("--voxel", a->voxel, "point map voxel [m] (default: the run's mapping.point_map.voxel_m)");
  cmd->add_option("--resolution", a->resolution, "OctoMap leaf size [m] (default: the run's mapping.octomap.resolution_m)");
  cmd->add_option("--config", a->config, "take the mapping parameters from this config instead of the run's");
  return {cmd, [a] {
            config::Config c = runConfig(a->run, a->config);
            // A value given here is checked as the config's own is (its range), and named by its option.
            const std::pair<const char*, const std::optional<double>*> given[] = {
                {"--voxel", &a->voxel}, {"--resolution", &a->resolution}};
            const char* keys[] = {"mapping.point_map.voxel_m", "mapping.octomap.resolution_m"};
            for (size_t i = 0; i < 2; ++i) {
              if (!*given[i].second) continue;
              char value[40];
              std::snprintf(value, sizeof value, "%.17g", **given[i].second);
              c.applyOverride(std::string(keys[i]) + "=" + value);
              try {
                mapping::Params::fromYaml(c.section("mapping"));
              } catch (const config::ConfigError& e) {
                throw std::invalid_argument(std::string(given[i].first) + " " + value + ": " + e.what());
              }
            }
            const mapping::Params p = mapping::Params::fromYaml(c.section("mapping"));
            const fs::path out(a->out);
            if (out.has_parent_path()) fs::create_directories(out.parent_path());
            const auto r = mapping::reexport(a->run, out, p);
            if (r.leaves > 0)
              std::printf("gcslam map: %zu keyframes into %s (OctoMap %.2f m, %zu leaves) in %.1f s\n", r.keyframes,
                          a->out.c_str(), p.occupancy.resolution_m, r.leaves, r.ms / 1000);
            else
              std::printf("gcslam map: %zu keyframes into %s (%zu points, voxel %.2f m) in %.1f s\n", r.keyframes,
                          a->out.c_str(), r.points, p.cloud.voxel_m, r.ms / 1000);
            return 0;
          }};
}

Command addMerge(CLI::App& app) {
  struct Args {
    std::string a, b, out;
    bool progress = true;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("merge", "two finished sessions of one place into one run folder: one graph, map, "
                                          "OctoMap and place database, in A's frame");
  cmd->add_option("A", a->a, "the first session's run folder (its frame is kept)")->required();
  cmd->add_option("B", a->b, "the second, recorded later; placed in A by its places, no pose needed")->required();
  cmd->add_option("-o,--out", a->out, "the merged run folder (absent or empty); usable as --map or as the next A")->required();
  cmd->add_flag("!--no-progress", a->progress, "no progress output");
  return {cmd, [a] {
            runtime::mergeRuns(a->a, a->b, a->out, runtime::MergeOptions{a->progress});
            return 0;
          }};
}

Command addEvalMap(CLI::App& app) {
  struct Args {
    std::string world, map, json, config;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("eval-map", "a run's map.pcd and map.bt against the simulator's true world");
  cmd->add_option("--world", a->world, "sim:<scenario>[?seed=N]")->required();
  cmd->add_option("--map", a->map, "the run's folder (map.pcd, map.bt)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--json", a->json, "write the figures as JSON");
  cmd->add_option("--config", a->config, "take the simulator section from this config (default: the run's own)");
  return {cmd, [a] {
            const config::Config c = runConfig(a->map, a->config);
            const auto j = runtime::evaluateMap(a->world, c.section("simulator"), a->map);
            std::printf("%s", runtime::mapAccuracyTable(j).c_str());
            if (!a->json.empty()) writeFileAtomic(a->json, j.dump(2) + "\n");
            return 0;
          }};
}

/// Replaces this process by `argv` (execvp: a bare name is looked up in PATH); returns 1 with
/// the reason if it cannot.
int execReplace(std::vector<std::string> argv, const char* who) {
  std::vector<char*> args;
  for (auto& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  ::execvp(args[0], args.data());
  std::fprintf(stderr, "%s: cannot start %s: %s\n", who, args[0], std::strerror(errno));
  return 1;
}

/// `gcslam spy`: lcm-spy with our message classes, so every GCSLAM channel decodes. lcm-spy
/// finds LCM types through CLASSPATH (its ClassDiscoverer); Debian's script passes -Xincgc,
/// which Java 17 refuses unless told to ignore unknown options (docs/DECISIONS.md 63).
Command addSpy(CLI::App& app) {
  struct Args {
    std::string config, url;
    bool list = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("spy", "watch every GCSLAM channel, decoded, in lcm-spy");
  cmd->add_option("--config", a->config, "YAML config (its runtime.lcm_url)")->check(CLI::ExistingFile);
  cmd->add_option("--lcm-url", a->url, "LCM URL (default: runtime.lcm_url)");
  cmd->add_flag("--list-types", a->list, "list the message classes lcm-spy will find, and exit");
  return {cmd, [a] {
            const fs::path jar = fs::weakly_canonical(selfDir() / ".." / "share" / "java" / "gcslam_lcmtypes.jar");
            if (!fs::exists(jar))
              throw std::runtime_error("the message classes " + jar.string() + " are missing: build the target gcslam_lcmtypes_jar");
            for (const char* dep : {"/usr/share/java/lcm.jar", "/usr/share/java/jchart2d.jar"})
              if (!fs::exists(dep))
                throw std::runtime_error(std::string(dep) + " is missing: install liblcm-java and libjchart2d-java (scripts/setup)");
            const char* old = std::getenv("CLASSPATH");
            const std::string cp = jar.string() + (old && *old ? std::string(":") + old : std::string());
            ::setenv("CLASSPATH", cp.c_str(), 1);
            ::setenv("JDK_JAVA_OPTIONS", "-XX:+IgnoreUnrecognizedVMOptions", 1);
            std::vector<std::string> argv;
            if (a->list) {
              argv = {"java", "-cp", "/usr/share/java/lcm.jar", "lcm.util.ClassDiscoverer"};
            } else {
              auto set = [](const char* name) {
                const char* v = std::getenv(name);
                return v && *v;
              };
              if (!set("DISPLAY") && !set("WAYLAND_DISPLAY"))
                throw std::runtime_error("lcm-spy opens a window and no display is set (DISPLAY); on a headless "
                                         "vehicle computer run `gcslam spy --lcm-url URL` on a laptop of the same network");
              const std::string url = a->url.empty() ? gcslam::lcm::loadStackConfig(a->config).runtime.lcm_url : a->url;
              argv = {"lcm-spy", "--lcm-url=" + url};
              std::fprintf(stderr, "gcslam spy: lcm-spy on %s with %s\n", url.c_str(), jar.string().c_str());
            }
            return execReplace(std::move(argv), "gcslam spy");
          }};
}

/// `gcslam view ...`: the browser view, gcslam-view beside this executable, with the same
/// arguments (`gcslam view --help` lists them).
Command addView(CLI::App& app) {
  auto* cmd = app.add_subcommand("view", "a live 3D view of the stack, a log or a finished run in the browser (gcslam-view)");
  cmd->prefix_command();
  cmd->set_help_flag();  // --help goes to gcslam-view
  return {cmd, [cmd] {
            std::vector<std::string> argv = {(selfDir() / "gcslam-view").string()};
            for (const auto& a : cmd->remaining()) argv.push_back(a);
            return execReplace(std::move(argv), "gcslam view");
          }};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"GC-SLAM: LiDAR-inertial SLAM with a gravity constraint"};
  app.require_subcommand(1);
  auto* import = app.add_subcommand("import", "convert a dataset into a rawlog");
  import->require_subcommand(1);
  const std::vector<Command> commands = {addRun(app),           addEval(app),
                                         addReport(app),        addImportKitti(*import),
                                         addImportRosbag(*import), addSim(app),
                                         addLaunch(app),        addMap(app),
                                         addEvalMap(app),       addSpy(app),
                                         addView(app),          addMerge(app)};
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    for (const auto& c : commands)
      if (*c.app) return c.run();
  } catch (const checkpoint::Refused& e) {
    std::fprintf(stderr, "gcslam: refused: %s\n", e.what());
    return cli::kExitRefused;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam: %s\n", e.what());
    return 1;
  }
  return 0;
}
