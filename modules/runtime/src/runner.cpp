#include "gcslam/runtime/runner.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <map>
#include <sstream>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/node.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "gcslam/eval/plots.hpp"
#include "gcslam/eval/resources.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/runtime/input.hpp"
#include "gcslam/runtime/modules.hpp"

namespace gcslam::runtime {
namespace fs = std::filesystem;

namespace {

/// Collects what the modules publish for the run's outputs.
class Recorder : public Node {
 public:
  Recorder(lcm::LCM& lcm, const Channels& ch) : Node(lcm, "runner", NodeOptions{ch.status, 0}) {
    subscribe<gcslam::odometry_t>(ch.odometry, [this](const gcslam::odometry_t& m) {
      odometry_.push_back(fromLcm(m));
    });
    subscribe<gcslam::pose_t>(ch.pose, [this](const gcslam::pose_t& m) {
      poses_.push_back(fromLcm(m));
    });
    subscribe<gcslam::path_t>(ch.path, [this](const gcslam::path_t& m) {
      std::vector<StampedPose> p;
      for (int i = 0; i < m.num_poses; ++i)
        p.push_back(StampedPose{m.utimes[i], fromPositionQwxyz(m.position[i].data(),
                                                               m.q_wxyz[i].data())});
      path_ = std::move(p);
    });
    subscribe<gcslam::status_t>(ch.status, [this](const gcslam::status_t& m) {
      if (m.module != "runner") status_[m.module] = m;
    });
  }
  /// The best trajectory available: the optimised path, else corrected poses, else odometry.
  std::pair<std::string, const std::vector<StampedPose>*> trajectory() const {
    if (!path_.empty()) return {"path", &path_};
    if (!poses_.empty()) return {"pose", &poses_};
    if (!odometry_.empty()) return {"odometry", &odometry_};
    return {"", nullptr};
  }
  const std::map<std::string, gcslam::status_t>& statuses() const { return status_; }

 private:
  std::vector<StampedPose> odometry_, poses_, path_;
  std::map<std::string, gcslam::status_t> status_;
};

void drain(lcm::LCM& lcm) {
  while (lcm.handleTimeout(0) > 0) {
  }
}

}  // namespace

RunSummary runOffline(const RunOptions& o) {
  auto cfg = config::Config::fromFile(o.config);
  for (const auto& kv : o.overrides) cfg.applyOverride(kv);
  cfg.checkTopLevelKeys(knownTopLevelKeys());
  const Channels channels = Channels::fromYaml(cfg.section("channels"));
  const RuntimeParams params = RuntimeParams::fromYaml(cfg.section("runtime"));
  log::setLevel(log::parseLevel(params.log_level));
  const std::vector<std::string> module_names = o.modules_given ? o.modules : modulesOf(cfg);
  for (const auto& m : module_names) findModule(m);  // fail before any work on a bad name
  if (o.input.empty()) throw std::runtime_error("no --input given");
  if (o.out_dir.empty()) throw std::runtime_error("no --out directory given");
  if (!o.gt.empty()) eval::detectFormat(o.gt);  // a bad ground truth fails before the run

  lcm::LCM lcm("memq://");
  if (!lcm.good()) throw std::runtime_error("cannot create the in-process memq:// LCM");
  // Status only on demand (period 0): wall-clock reports would make runs differ.
  const NodeOptions node_options{channels.status, 0};
  std::vector<std::unique_ptr<Node>> nodes;
  for (const auto& m : module_names)
    nodes.push_back(findModule(m).create(lcm, cfg, channels, node_options));
  Recorder recorder(lcm, channels);

  auto input = openInput(o.input, channels, params, cfg);
  GCSLAM_INFO("run", "input: " << input->describe() << "; modules: "
                               << (module_names.empty() ? std::string("none")
                                                        : [&] {
                                                            std::string s;
                                                            for (auto& m : module_names)
                                                              s += (s.empty() ? "" : ",") + m;
                                                            return s;
                                                          }()));
  fs::create_directories(o.out_dir);

  RunSummary summary;
  Progress progress("gcslam run", input->totalScans());
  eval::ResourceMonitor resources;
  // timing.csv: per scan, the input time (reading, validating, encoding) and each module's
  // handler time.
  std::ostringstream timing;
  timing << "scan,utime,input_ms";
  for (const auto& m : module_names) timing << "," << m << "_ms";
  timing << ",total_ms\n";
  // A module may do a scan's work later than its arrival (the odometry waits for the IMU to
  // cover the sweep): each row holds what the modules did from this scan to the next one.
  std::vector<double> busy_at_scan(nodes.size(), 0.0);
  int64_t row_scan = -1, row_utime = 0;
  double row_input_ms = 0;
  auto closeRow = [&]() {
    if (row_scan < 0) return;
    char b[64];
    std::snprintf(b, sizeof b, "%lld,%lld,%.3f", static_cast<long long>(row_scan),
                  static_cast<long long>(row_utime), row_input_ms);
    timing << b;
    double total = row_input_ms;
    for (size_t i = 0; i < nodes.size(); ++i) {
      const double ms = nodes[i]->busyMs() - busy_at_scan[i];
      total += ms;
      std::snprintf(b, sizeof b, ",%.3f", ms);
      timing << b;
    }
    std::snprintf(b, sizeof b, ",%.3f\n", total);
    timing << b;
  };
  using Clock = std::chrono::steady_clock;
  while (true) {
    const auto t_in = Clock::now();
    auto msg = input->next();
    if (!msg) break;
    const double input_ms = std::chrono::duration<double, std::milli>(Clock::now() - t_in).count();
    if (msg->is_scan) {
      closeRow();
      row_scan = summary.scans;
      row_utime = msg->utime;
      row_input_ms = 0;
      for (size_t i = 0; i < nodes.size(); ++i) busy_at_scan[i] = nodes[i]->busyMs();
      ++summary.scans;
      resources.sample();
    }
    row_input_ms += input_ms;
    lcm.publish(msg->channel, msg->bytes.data(), static_cast<unsigned>(msg->bytes.size()));
    drain(lcm);
    ++summary.messages_in;
    if (o.progress) progress.update(summary.scans, input->progress());
  }
  for (auto& n : nodes) {
    n->finish();
    drain(lcm);
  }
  closeRow();
  for (auto& n : nodes) n->publishStatus();
  drain(lcm);
  if (o.progress) progress.finish(summary.scans);

  // Outputs: every file written atomically, only after the whole input was processed.
  writeFileAtomic(o.out_dir / "config_used.yaml", cfg.toYaml());
  const auto [source, traj] = recorder.trajectory();
  summary.trajectory_source = source;
  if (traj) {
    writeTum(o.out_dir / "trajectory.tum", *traj);
    writeKitti(o.out_dir / "trajectory_kitti.txt", *traj);
    summary.trajectory_poses = static_cast<int64_t>(traj->size());
  } else {
    GCSLAM_WARN("run", "no module published poses (" << channels.path << ", " << channels.pose
                                                     << " or " << channels.odometry
                                                     << "): no trajectory written");
  }

  nlohmann::ordered_json st;
  st["input"]["source"] = input->describe();
  st["input"]["messages"] = summary.messages_in;
  st["input"]["scans"] = summary.scans;
  st["input"]["per_kind"] = input->counts();
  st["input"]["rejected"] = input->rejected();
  st["input"]["timestamps"] = input->timing();
  st["modules"] = nlohmann::ordered_json::object();
  for (const auto& name : module_names) {
    auto it = recorder.statuses().find(name);
    if (it == recorder.statuses().end()) continue;
    const auto& s = it->second;
    st["modules"][name] = {{"messages_in", s.messages_in}, {"messages_out", s.messages_out},
                           {"drops", s.drops},             {"errors", s.errors},
                           {"health", s.health},           {"last_message", s.message}};
  }
  st["trajectory"] = {{"source", source}, {"poses", summary.trajectory_poses}};
  writeFileAtomic(o.out_dir / "status.json", st.dump(2) + "\n");
  writeFileAtomic(o.out_dir / "timing.csv", timing.str());
  writeFileAtomic(o.out_dir / "resources.json", eval::toJson(resources.finish()).dump(2) + "\n");

  // Ground truth: --gt, else the input's own (the simulator's, a dataset's reference), which
  // is also written as gt.tum.
  std::vector<StampedPose> gt;
  bool gt_by_index = false;
  if (!o.gt.empty()) {
    eval::TrajectoryFormat fmt;
    gt = eval::readTrajectory(o.gt, &fmt);
    gt_by_index = fmt == eval::TrajectoryFormat::Kitti;
  } else if (auto own = input->groundTruth()) {
    gt = std::move(*own);
    writeTum(o.out_dir / "gt.tum", gt);
    summary.gt_written = true;
  }
  if (!gt.empty()) {
    if (!traj) {
      if (!o.gt.empty()) GCSLAM_WARN("run", "--gt given but no trajectory was produced: no metrics.json");
    } else {
      const auto e = eval::evaluate(gt, *traj, gt_by_index, {});
      writeFileAtomic(o.out_dir / "metrics.json", eval::toJson(e).dump(2) + "\n");
      summary.metrics_written = true;
      for (const auto& w : e.warnings) GCSLAM_WARN("eval", w);
      try {
        eval::writeTrajectoryPlots(e, o.out_dir / "plots", o.out_dir.filename().string());
      } catch (const std::exception& ex) {
        GCSLAM_WARN("run", "plots not written: " << ex.what());
      }
    }
  }
  if (summary.scans > 0) {
    try {
      eval::writeTimingPlot(o.out_dir / "timing.csv", o.out_dir / "plots");
    } catch (const std::exception& ex) {
      GCSLAM_WARN("run", "timing plot not written: " << ex.what());
    }
  }
  return summary;
}

}  // namespace gcslam::runtime
