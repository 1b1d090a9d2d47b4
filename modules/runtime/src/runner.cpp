#include "gcslam/runtime/runner.hpp"

#include <nlohmann/json.hpp>

#include <cerrno>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/lcm/node.hpp"
#include "gcslam/common/timer.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "gcslam/eval/plots.hpp"
#include "gcslam/eval/resources.hpp"
#include "gcslam/runtime/input.hpp"
#include "gcslam/runtime/map_eval.hpp"
#include "gcslam/runtime/modules.hpp"
#include "gcslam/runtime/recorder.hpp"
#include "gcslam/simulator/simulator.hpp"

namespace gcslam::runtime {
namespace fs = std::filesystem;

namespace {

/// gps.csv: the fixes of a run, for the viewer and for plots (utime [us], WGS84, fix type,
/// horizontal 1-sigma [m] from the ENU covariance).
void writeGpsCsv(const fs::path& path, const std::vector<GpsFix>& fixes) {
  std::ostringstream out;
  out.precision(12);
  out << "utime,latitude_deg,longitude_deg,altitude_m,fix_type,sigma_h_m\n";
  for (const auto& f : fixes)
    out << f.utime << "," << f.latitude_deg << "," << f.longitude_deg << "," << f.altitude_m << ","
        << int(f.fix_type) << "," << std::sqrt(std::max(0.0, (f.cov_enu(0, 0) + f.cov_enu(1, 1)) / 2)) << "\n";
  writeFileAtomic(path, out.str());
}

void drain(::lcm::LCM& lcm) {
  while (lcm.handleTimeout(0) > 0) {
  }
}

/// timing.csv: per scan, the input time (reading, validating, encoding) and each module's
/// handler time. A module may do a scan's work later than its arrival (the odometry waits for
/// the IMU to cover the sweep): each row holds what the modules did from this scan to the next.
class TimingTable {
 public:
  TimingTable(const std::vector<std::string>& modules, const std::vector<std::unique_ptr<lcm::Node>>& nodes)
      : nodes_(nodes), busy_at_scan_(nodes.size(), 0.0) {
    csv_ << "scan,utime,input_ms";
    for (const auto& m : modules) csv_ << "," << m << "_ms";
    csv_ << ",total_ms\n";
  }
  /// A new scan begins a new row (and closes the previous one).
  void beginScan(int64_t scan, int64_t utime) {
    closeRow();
    row_scan_ = scan;
    row_utime_ = utime;
    row_input_ms_ = 0;
    for (size_t i = 0; i < nodes_.size(); ++i) busy_at_scan_[i] = nodes_[i]->busyMs();
  }
  void addInput(double ms) { row_input_ms_ += ms; }
  /// The finished table (the last row closed).
  std::string finish() {
    closeRow();
    return csv_.str();
  }

 private:
  void closeRow() {
    if (row_scan_ < 0) return;
    char b[64];
    std::snprintf(b, sizeof b, "%lld,%lld,%.3f", static_cast<long long>(row_scan_),
                  static_cast<long long>(row_utime_), row_input_ms_);
    csv_ << b;
    double total = row_input_ms_;
    for (size_t i = 0; i < nodes_.size(); ++i) {
      const double ms = nodes_[i]->busyMs() - busy_at_scan_[i];
      total += ms;
      std::snprintf(b, sizeof b, ",%.3f", ms);
      csv_ << b;
    }
    std::snprintf(b, sizeof b, ",%.3f\n", total);
    csv_ << b;
    row_scan_ = -1;
  }

  const std::vector<std::unique_ptr<lcm::Node>>& nodes_;
  std::vector<double> busy_at_scan_;
  std::ostringstream csv_;
  int64_t row_scan_ = -1, row_utime_ = 0;
  double row_input_ms_ = 0;
};

/// Every message of the run into an LCM log (`--record`), stamped with the input time of the
/// message that caused it (so the log replays at the data's pace and is the same for the same
/// run); written to a temporary file and renamed when the run ends, like every output.
class LogRecorder {
 public:
  LogRecorder(::lcm::LCM& lcm, const fs::path& path, const std::string& channels) : lcm_(lcm), file_(path) {
    log_.emplace(file_.tempPath().string(), "w");
    if (!log_->good()) throw std::runtime_error("cannot write the LCM log " + path.string());
    subscription_ = lcm.subscribeFunction(channels, &LogRecorder::onMessage, this);
  }
  ~LogRecorder() {
    if (subscription_) lcm_.unsubscribe(subscription_);
  }
  void setTime(int64_t utime) { utime_ = utime; }
  /// Closes and renames the log; returns the messages recorded.
  int64_t close() {
    lcm_.unsubscribe(subscription_);
    subscription_ = nullptr;
    log_.reset();
    file_.commit();
    return events_;
  }

 private:
  static void onMessage(const ::lcm::ReceiveBuffer* rbuf, const std::string& channel, LogRecorder* self) {
    ::lcm::LogEvent e;
    e.eventnum = self->events_++;
    e.timestamp = self->utime_;
    e.channel = channel;
    e.datalen = static_cast<int32_t>(rbuf->data_size);
    e.data = rbuf->data;
    errno = 0;
    if (self->log_->writeEvent(&e) != 0)
      throw std::runtime_error("writing the LCM log failed: " + writeError(errno));
  }
  ::lcm::LCM& lcm_;
  AtomicFile file_;
  std::optional<::lcm::LogFile> log_;
  ::lcm::Subscription* subscription_ = nullptr;
  int64_t events_ = 0, utime_ = 0;
};

/// Everything a run sets up before the first input message.
struct Stack {
  lcm::StackConfig config;
  std::vector<std::string> modules;
  ::lcm::LCM lcm{"memq://"};
  std::vector<std::unique_ptr<lcm::Node>> nodes;
};

void setUp(const RunOptions& o, Stack& s) {
  s.config = lcm::loadStackConfig(o.config, o.overrides);
  log::setLevel(s.config.runtime.logLevel());
  s.modules = o.modules_given ? o.modules : s.config.modules;
  for (const auto& m : s.modules) findModule(m);  // fail before any work on a bad name
  if (o.input.empty()) throw std::runtime_error("no --input given");
  if (o.out_dir.empty()) throw std::runtime_error("no --out directory given");
  if (!o.gt.empty()) eval::detectFormat(o.gt);  // a bad ground truth fails before the run
  if (!s.lcm.good()) throw std::runtime_error("cannot create the in-process memq:// LCM");
  // Status only on demand (period 0): wall-clock reports would make runs differ.
  const lcm::NodeOptions node_options{s.config.channels.status, 0, Execution::Inline, o.out_dir};
  for (const auto& m : s.modules) s.nodes.push_back(findModule(m).create(s.lcm, s.config, node_options));
}

/// lcm::Channels an LCM log input also replays: those of the modules that are not running (a
/// recorded front-end feeding a back-end run).
std::map<std::string, std::string> replayedOutputs(const Stack& s) {
  std::map<std::string, std::string> out;
  for (const auto& m : availableModules()) {
    if (std::find(s.modules.begin(), s.modules.end(), m.name) != s.modules.end()) continue;
    for (const auto& ch : m.publishes(s.config.channels)) out[ch] = m.name + ":" + ch;
  }
  return out;
}

/// Publishes every input message, draining the queue after each (deterministic), then lets
/// every node finish and report its status.
void feedInput(InputStream& input, Stack& s, const RunOptions& o, TimingTable& timing,
               eval::ResourceMonitor& resources, RunSummary& summary, LogRecorder* log) {
  Progress progress("gcslam run", input.totalScans());
  while (true) {
    if (o.stop && o.stop()) {
      summary.stopped = (o.stop_reason ? o.stop_reason() : std::string("asked to stop")) + " after " +
                        std::to_string(summary.scans) + " scans (" + std::to_string(summary.messages_in) +
                        " input messages)";
      GCSLAM_WARN("run", "stopping: " << summary.stopped << "; finishing what is in flight and writing the outputs");
      break;
    }
    double input_ms = 0;
    std::optional<Encoded> msg;
    {
      ScopedTimer t(&input_ms);
      msg = input.next();
    }
    if (!msg) break;
    if (msg->is_scan) {
      timing.beginScan(summary.scans, msg->utime);
      ++summary.scans;
      resources.sample();
    }
    timing.addInput(input_ms);
    if (log) log->setTime(msg->utime);
    s.lcm.publish(msg->channel, msg->bytes.data(), static_cast<unsigned>(msg->bytes.size()));
    drain(s.lcm);
    ++summary.messages_in;
    if (o.progress) progress.update(summary.scans, input.progress());
  }
  for (auto& n : s.nodes) {
    n->finish();
    drain(s.lcm);
  }
  for (auto& n : s.nodes) n->publishStatus();
  drain(s.lcm);
  if (o.progress) progress.finish(summary.scans);
}

nlohmann::ordered_json statusJson(const InputStream& input, const std::vector<std::string>& modules,
                                  const Recorder& recorder, const RunSummary& summary) {
  nlohmann::ordered_json st;
  st["input"]["source"] = input.describe();
  st["input"]["messages"] = summary.messages_in;
  st["input"]["scans"] = summary.scans;
  st["input"]["per_kind"] = input.counts();
  st["input"]["rejected"] = input.rejected();
  st["input"]["timestamps"] = input.timing();
  st["input"]["unused"] = input.unused();
  st["input"]["damage"] = nlohmann::ordered_json::array();
  for (const auto& d : input.damage())
    st["input"]["damage"].push_back({{"file", d.file}, {"location", d.location}, {"problem", d.problem}});
  st["input"]["complete"] = input.damage().empty();
  if (const auto truth = input.truth(); !truth.empty()) st["input"]["truth"] = truth;
  st["modules"] = modulesJson(modules, recorder);
  st["trajectory"] = {{"source", summary.trajectory_source}, {"poses", summary.trajectory_poses}};
  // Whether the outputs hold the whole input: false after damage or a stop, and why.
  st["complete"] = summary.complete();
  if (!summary.stopped.empty()) st["stopped"] = summary.stopped;
  return st;
}

/// Ground truth: --gt, else the input's own (the simulator's, a dataset's reference), which is
/// also written as gt.tum; with a trajectory, metrics.json and the plots.
void writeEvaluation(const RunOptions& o, const InputStream& input,
                     const std::vector<StampedPose>* traj, RunSummary& summary) {
  std::vector<StampedPose> gt;
  bool gt_by_index = false;
  if (!o.gt.empty()) {
    eval::TrajectoryFormat fmt;
    gt = eval::readTrajectory(o.gt, &fmt);
    gt_by_index = fmt == eval::TrajectoryFormat::Kitti;
  } else if (auto own = input.groundTruth()) {
    gt = std::move(*own);
    writeTum(o.out_dir / "gt.tum", gt);
    summary.gt_written = true;
  }
  if (gt.empty()) return;
  if (!traj) {
    if (!o.gt.empty()) GCSLAM_WARN("run", "--gt given but no trajectory was produced: no metrics.json");
    return;
  }
  // A run too short to evaluate keeps its other outputs: the reason is a warning.
  eval::Evaluation e;
  try {
    e = eval::evaluate(gt, *traj, gt_by_index ? eval::Pairing::ByIndex : eval::Pairing::ByTime, {});
  } catch (const std::exception& ex) {
    GCSLAM_WARN("run", "no metrics.json: " << ex.what());
    return;
  }
  if (const auto bad = eval::nonFiniteMetric(e)) {
    GCSLAM_WARN("run", "no metrics.json: the " << *bad << " metric is not finite");
    return;
  }
  writeFileAtomic(o.out_dir / "metrics.json", eval::toJson(e).dump(2) + "\n");
  summary.metrics_written = true;
  for (const auto& w : e.warnings) GCSLAM_WARN("eval", w);
  try {
    eval::writeTrajectoryPlots(e, o.out_dir / "plots", o.out_dir.filename().string());
  } catch (const std::exception& ex) {
    GCSLAM_WARN("run", "plots not written: " << ex.what());
  }
}

/// Every output, each written atomically, only after the whole input was processed.
void writeOutputs(const RunOptions& o, const Stack& s, const InputStream& input, const Recorder& recorder,
                  const std::string& timing_csv, const eval::Resources& resources, RunSummary& summary) {
  writeFileAtomic(o.out_dir / "config_used.yaml", s.config.config.toYaml());
  const auto [source, traj] = recorder.trajectory();
  summary.trajectory_source = source;
  if (traj) {
    writeTum(o.out_dir / "trajectory.tum", *traj);
    writeKitti(o.out_dir / "trajectory_kitti.txt", *traj);
    summary.trajectory_poses = static_cast<int64_t>(traj->size());
    if (source == "path" && !recorder.poses().empty()) {
      writeTum(o.out_dir / "pose.tum", recorder.poses());
      summary.pose_file_written = true;
    }
    if (source != "odometry" && !recorder.odometry().empty()) {
      writeTum(o.out_dir / "odometry.tum", recorder.odometry());
      summary.odometry_file_written = true;
    }
  } else {
    const lcm::Channels& ch = s.config.channels;
    GCSLAM_WARN("run", "no module published poses (" << ch.path << ", " << ch.pose << " or "
                                                     << ch.odometry << "): no trajectory written");
  }
  if (!recorder.gps().empty()) {
    writeGpsCsv(o.out_dir / "gps.csv", recorder.gps());
    summary.gps_file_written = true;
  }
  writeFileAtomic(o.out_dir / "status.json", statusJson(input, s.modules, recorder, summary).dump(2) + "\n");
  writeFileAtomic(o.out_dir / "timing.csv", timing_csv);
  writeFileAtomic(o.out_dir / "resources.json", eval::toJson(resources).dump(2) + "\n");
  writeEvaluation(o, input, traj, summary);
  if (summary.scans > 0) {
    try {
      eval::writeTimingPlot(o.out_dir / "timing.csv", o.out_dir / "plots");
    } catch (const std::exception& ex) {
      GCSLAM_WARN("run", "timing plot not written: " << ex.what());
    }
  }
}

/// A simulated run that built maps: their accuracy against the true world, in metrics.json.
void writeMapAccuracy(const RunOptions& o, const Stack& s, RunSummary& summary) {
  if (std::find(s.modules.begin(), s.modules.end(), "mapping") == s.modules.end()) return;
  std::string scenario;
  std::optional<uint32_t> seed;
  std::optional<double> duration;
  if (!sim::parseSimSpec(o.input, &scenario, &seed, &duration)) return;
  if (!fs::exists(o.out_dir / "map.pcd") && !fs::exists(o.out_dir / "map.bt")) return;
  try {
    const auto j = evaluateMap(o.input, s.config.config.section("simulator"), o.out_dir);
    const fs::path metrics = o.out_dir / "metrics.json";
    nlohmann::ordered_json m = fs::exists(metrics) ? nlohmann::ordered_json::parse(readFile(metrics))
                                                   : nlohmann::ordered_json::object();
    m["map"] = j;
    writeFileAtomic(metrics, m.dump(2) + "\n");
    summary.metrics_written = true;
    GCSLAM_INFO("run", mapAccuracyTable(j));
  } catch (const std::exception& e) {
    GCSLAM_WARN("run", "map accuracy not measured: " << e.what());
  }
}

/// An input without a single LiDAR scan (and no recorded front-end outputs to replay) cannot
/// give a trajectory: say what it held and fail, after status.json recorded it.
void throwIfNothingToMap(const InputStream& input, const RunSummary& summary) {
  if (summary.scans > 0) return;
  const auto counts = input.counts();
  for (const auto& [kind, n] : counts)
    if (kind != "imu" && kind != "gps" && kind != "wheel" && n > 0) return;  // replayed outputs
  std::string held;
  for (const auto& [kind, n] : counts) held += (held.empty() ? "" : ", ") + std::to_string(n) + " " + kind;
  for (const auto& [name, n] : input.unused())
    held += (held.empty() ? "" : ", ") + std::to_string(n) + " " + name + " (not used)";
  for (const auto& [reason, n] : input.rejected())
    held += (held.empty() ? "" : ", ") + std::to_string(n) + " rejected (" + reason + ")";
  throw std::runtime_error(input.describe() + " holds no LiDAR scan the stack can use" +
                           (held.empty() ? std::string(" (no records at all)") : "; it held: " + held) +
                           ". status.json in the output folder lists what was read.");
}

}  // namespace

RunSummary runOffline(const RunOptions& o) {
  Stack stack;
  setUp(o, stack);
  Recorder recorder(stack.lcm, stack.config.channels);
  auto input = openInput(o.input, stack.config, replayedOutputs(stack));
  std::unique_ptr<LogRecorder> log;
  if (!o.record.empty()) {
    if (o.record.has_parent_path()) fs::create_directories(o.record.parent_path());
    log = std::make_unique<LogRecorder>(stack.lcm, o.record, o.record_channels);
  }
  const std::string names = stack.modules.empty() ? std::string("none") : [&] {
    std::string s;
    for (const auto& m : stack.modules) s += (s.empty() ? "" : ",") + m;
    return s;
  }();
  GCSLAM_INFO("run", "input: " << input->describe() << "; modules: " << names);
  fs::create_directories(o.out_dir);

  RunSummary summary;
  eval::ResourceMonitor resources;
  TimingTable timing(stack.modules, stack.nodes);
  feedInput(*input, stack, o, timing, resources, summary, log.get());
  if (log) summary.recorded = log->close();
  summary.damage = input->damage();
  writeOutputs(o, stack, *input, recorder, timing.finish(), resources.finish(), summary);
  writeMapAccuracy(o, stack, summary);
  if (summary.stopped.empty()) throwIfNothingToMap(*input, summary);
  return summary;
}

}  // namespace gcslam::runtime
