#include "gcslam/runtime/runner.hpp"
#include "gcslam/runtime/session.hpp"

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <cerrno>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>

#include <lcm/eventlog.h>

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
#include "module_thread.hpp"
#include "gcslam/runtime/recorder.hpp"
#include "gcslam/runtime/run_cut.hpp"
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
  /// `busy`: per module, its handler time so far [ms]. `earlier`: the rows of the run before its
  /// cut (rowsSoFar), which a resumed run continues.
  TimingTable(const std::vector<std::string>& modules, std::vector<std::function<double()>> busy,
              const std::string& earlier = {})
      : busy_(std::move(busy)), busy_at_scan_(busy_.size(), 0.0) {
    if (!earlier.empty()) {
      csv_ << earlier;
      return;
    }
    csv_ << "scan,utime,input_ms";
    for (const auto& m : modules) csv_ << "," << m << "_ms";
    csv_ << ",total_ms\n";
  }
  /// The rows so far (the current one closed): a cut's.
  std::string rowsSoFar() {
    closeRow();
    return csv_.str();
  }
  /// A new scan begins a new row (and closes the previous one).
  void beginScan(int64_t scan, int64_t utime) {
    // A row starts where the one before ended: a module on its own thread works in between too.
    closeRow();
    row_scan_ = scan;
    row_utime_ = utime;
    row_input_ms_ = 0;
    if (!started_)
      for (size_t i = 0; i < busy_.size(); ++i) busy_at_scan_[i] = busy_[i]();
    started_ = true;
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
    for (size_t i = 0; i < busy_.size(); ++i) {
      const double now = busy_[i](), ms = now - busy_at_scan_[i];
      busy_at_scan_[i] = now;
      total += ms;
      std::snprintf(b, sizeof b, ",%.3f", ms);
      csv_ << b;
    }
    std::snprintf(b, sizeof b, ",%.3f\n", total);
    csv_ << b;
    row_scan_ = -1;
  }

  std::vector<std::function<double()>> busy_;
  std::vector<double> busy_at_scan_;
  std::ostringstream csv_;
  int64_t row_scan_ = -1, row_utime_ = 0;
  bool started_ = false;
  double row_input_ms_ = 0;
};

/// Every message of the run into an LCM log (`--record`), stamped with the input time of the
/// message that caused it (so the log replays at the data's pace and is the same for the same
/// run); written to `<log>.recording` and renamed when the run ends, like every output. A cut
/// takes its length; a resumed run cuts it back to that length and appends.
class LogRecorder {
 public:
  /// `keep_unfinished`: a run that fails leaves `<log>.recording` for its resume (a run with
  /// checkpoints) rather than removing it.
  LogRecorder(::lcm::LCM& lcm, const fs::path& path, const std::string& channels, const RunCut* cut,
              bool keep_unfinished)
      : lcm_(lcm), path_(path), temp_(path.string() + ".recording"), keep_unfinished_(keep_unfinished) {
    if (cut) {
      // A stopped run had renamed its recording into place: it continues from there.
      if (!fs::exists(temp_) && fs::exists(path_)) fs::rename(path_, temp_);
      if (!fs::exists(temp_))
        throw checkpoint::Refused("cannot continue the recording: neither " + temp_.string() + " nor " + path_.string() +
                                  " exists any more");
      if (fs::file_size(temp_) < cut->record_bytes)
        throw checkpoint::Refused(temp_.string() + ": " + std::to_string(fs::file_size(temp_)) +
                                  " bytes, shorter than at the run's cut (" + std::to_string(cut->record_bytes) + ")");
      fs::resize_file(temp_, cut->record_bytes);
      events_ = cut->record_events;
    }
    // LCM's C API: its event counter is the log's event numbers, which a resumed log continues.
    log_.reset(lcm_eventlog_create(temp_.c_str(), cut ? "a" : "w"));
    if (!log_) throw std::runtime_error("cannot write the LCM log " + temp_.string() + ": " + writeError(errno));
    log_->eventcount = events_;
    subscription_ = lcm.subscribeFunction(channels, &LogRecorder::onMessage, this);
  }
  ~LogRecorder() {
    if (subscription_) lcm_.unsubscribe(subscription_);
    if (log_ && !keep_unfinished_) {
      log_.reset();
      std::error_code ec;
      fs::remove(temp_, ec);
    }
  }
  void setTime(int64_t utime) { utime_ = utime; }
  /// On disk up to now: the events and the length [byte] (for a cut).
  std::pair<int64_t, uint64_t> sync() {
    FILE* f = log_->f;
    errno = 0;
    if (std::fflush(f) != 0 || ::fsync(fileno(f)) != 0)
      throw std::runtime_error("writing the LCM log " + temp_.string() + " failed: " + writeError(errno));
    return {events_, static_cast<uint64_t>(ftello(f))};
  }
  /// Closes and renames the log; returns the messages recorded.
  int64_t close() {
    lcm_.unsubscribe(subscription_);
    subscription_ = nullptr;
    log_.reset();
    renameDurably(temp_, path_);
    return events_;
  }

 private:
  static void onMessage(const ::lcm::ReceiveBuffer* rbuf, const std::string& channel, LogRecorder* self) {
    lcm_eventlog_event_t e{};
    e.eventnum = self->events_++;
    e.timestamp = self->utime_;
    e.channellen = static_cast<int32_t>(channel.size());
    e.datalen = static_cast<int32_t>(rbuf->data_size);
    e.channel = const_cast<char*>(channel.c_str());
    e.data = rbuf->data;
    errno = 0;
    if (lcm_eventlog_write_event(self->log_.get(), &e) != 0)
      throw std::runtime_error("writing the LCM log " + self->temp_.string() + " failed: " + writeError(errno));
  }
  struct Closer {
    void operator()(lcm_eventlog_t* l) const { lcm_eventlog_destroy(l); }
  };
  ::lcm::LCM& lcm_;
  fs::path path_, temp_;
  bool keep_unfinished_;
  std::unique_ptr<lcm_eventlog_t, Closer> log_;
  ::lcm::Subscription* subscription_ = nullptr;
  int64_t events_ = 0, utime_ = 0;
};

/// Messages that may wait for a module on its own thread: at most 64 keyframes of a 64-beam
/// LiDAR, about 25 MB; beyond them the runner waits (nothing is dropped).
constexpr size_t kModuleQueue = 64;

/// Everything a run sets up before the first input message.
struct Stack {
  lcm::StackConfig config;
  std::vector<std::string> modules;
  ::lcm::LCM lcm{"memq://"};
  std::vector<std::unique_ptr<lcm::Node>> nodes;
  /// Per node, its own thread (a leaf module, decision 88) or null (inline).
  std::vector<std::unique_ptr<ModuleThread>> threads;

  Stack() = default;
  Stack(const Stack&) = delete;
  Stack& operator=(const Stack&) = delete;
  /// The threads end before their nodes, the nodes before the threads' LCMs.
  ~Stack() { close(); }
  void close() {
    for (auto& t : threads)
      if (t) t->stop();
    nodes.clear();
  }
  /// `fn` on node i's own thread, after the messages queued for it (inline: now).
  void onNode(size_t i, const std::function<void()>& fn) {
    if (threads[i]) threads[i]->call(fn);
    else fn();
  }
  /// What the inline nodes and the threads' nodes published so far handled on the run's LCM.
  void settle() {
    drain(lcm);
    for (auto& t : threads)
      if (t) t->deliver();
    drain(lcm);
  }
  /// Per node, its handler time so far (TimingTable).
  std::vector<std::function<double()>> busyClocks() const {
    std::vector<std::function<double()>> out;
    for (size_t i = 0; i < nodes.size(); ++i) {
      if (const ModuleThread* t = threads[i].get()) out.emplace_back([t] { return t->busyMs(); });
      else out.emplace_back([n = nodes[i].get()] { return n->busyMs(); });
    }
    return out;
  }
};

/// `session`: the run's checkpoint session (empty: no checkpoint).
void setUp(const RunOptions& o, Stack& s, const std::string& session) {
  s.config = lcm::loadStackConfig(o.config, o.overrides);
  log::setLevel(s.config.runtime.logLevel());
  s.modules = o.modules_given ? o.modules : s.config.modules;
  for (const auto& m : s.modules) findModule(m);  // fail before any work on a bad name
  checkMapPrior(s.config, s.modules);
  if (o.input.empty()) throw std::runtime_error("no --input given");
  if (o.out_dir.empty()) throw std::runtime_error("no --out directory given");
  if (!o.gt.empty()) eval::detectFormat(o.gt);  // a bad ground truth fails before the run
  if (!s.lcm.good()) throw std::runtime_error("cannot create the in-process memq:// LCM");
  // Status only on demand (period 0): wall-clock reports would make runs differ.
  for (const auto& m : s.modules) {
    lcm::NodeOptions node_options{s.config.channels.status, 0, Execution::Inline, o.out_dir};
    if (!session.empty())
      node_options.checkpoint =
          lcm::checkpointOptions(s.config, m, o.out_dir, session, lcm::CheckpointOptions::Trigger::Runner);
    // A module no other one hears runs beside the others (decision 88), unless the run is
    // recorded: the log's order of its messages among the others' would depend on timing.
    std::unique_ptr<ModuleThread> thread;
    if (findModule(m).leaf && o.record.empty() && s.config.runtime.module_threads)
      thread = std::make_unique<ModuleThread>(s.lcm, kModuleQueue);
    s.nodes.push_back(findModule(m).create(thread ? thread->lcm() : s.lcm, s.config, node_options));
    if (thread) thread->attach(*s.nodes.back());
    s.threads.push_back(std::move(thread));
  }
}

/// A new run's checkpoint folder: a checkpoint of an earlier run there (killed or stopped) is
/// refused unless --fresh discards it; then the session and the config in effect.
void startCheckpoint(const RunOptions& o, const Stack& s, const std::string& session) {
  const fs::path dir = lcm::checkpointDir(o.out_dir);
  fs::create_directories(dir);
  checkpoint::writeSession(dir, session);
  writeFileAtomic(runConfigFile(o.out_dir), s.config.config.toYaml());
}

void refuseEarlierCheckpoint(const RunOptions& o) {
  const fs::path dir = lcm::checkpointDir(o.out_dir);
  std::error_code ec;
  if (!fs::exists(dir, ec) || fs::is_empty(dir, ec)) return;
  if (o.fresh) {
    fs::remove_all(dir);
    GCSLAM_INFO("run", "--fresh: the checkpoint in " << dir.string() << " discarded");
    return;
  }
  throw checkpoint::Refused(o.out_dir.string() + " holds the checkpoint of a run that did not finish (" + dir.string() +
                            "): gcslam run --resume " + o.out_dir.string() + " continues it, --fresh discards it");
}

/// The run's cuts (docs/DECISIONS.md 79): every module's state and the run's own at one input
/// position, into RUN/checkpoint/run.cut, atomically. A cut that cannot be written (a full disk)
/// is warned about and the run goes on with the previous one.
class Cutter {
 public:
  Cutter(const RunOptions& o, Stack& s, Recorder& recorder, const std::string& session, RunCut base)
      : o_(o), stack_(s), recorder_(recorder), base_(std::move(base)),
        identity_(runIdentity(session, readFile(runConfigFile(o.out_dir)))), last_(Clock::now()) {}
  bool due() const { return std::chrono::duration<double>(Clock::now() - last_).count() >= o_.checkpoint_period_s; }
  /// `next`: the input message about to be published (null: the run is stopping).
  void cut(const RunSummary& summary, TimingTable& timing, LogRecorder* log, const Encoded* next) {
    const auto t0 = Clock::now();
    RunCut c = base_;
    c.messages_in = summary.messages_in;
    c.scans = summary.scans;
    if (next) {
      c.next_known = true;
      c.next_utime = next->utime;
      c.next_channel = next->channel;
    }
    c.timing_csv = timing.rowsSoFar();
    try {
      if (log) std::tie(c.record_events, c.record_bytes) = log->sync();
      c.recorder = recorder_.save();
      // Every message before the cut handled, everywhere: the nodes' states are of one position.
      c.parts.resize(stack_.nodes.size());
      for (size_t i = 0; i < stack_.nodes.size(); ++i) stack_.onNode(i, [&] { c.parts[i] = stack_.nodes[i]->cut(); });
      checkpoint::writeSnapshot(runCutFile(o_.out_dir), identity_, kRunCutVersion, encodeRunCut(c));
      for (size_t i = 0; i < stack_.nodes.size(); ++i) stack_.onNode(i, [&] { stack_.nodes[i]->cutCommitted(); });
      ++cuts_;
    } catch (const std::runtime_error& e) {
      if (failures_++ == 0) GCSLAM_WARN("run", "a cut of the run's state was not written (the previous one stays): " << e.what());
    }
    last_ = Clock::now();
    ms_ += std::chrono::duration<double, std::milli>(last_ - t0).count();
  }
  int64_t cuts() const { return cuts_; }
  double msMean() const { return cuts_ ? ms_ / static_cast<double>(cuts_) : 0.0; }
  int64_t failures() const { return failures_; }

 private:
  using Clock = std::chrono::steady_clock;
  const RunOptions& o_;
  Stack& stack_;
  Recorder& recorder_;
  RunCut base_;
  checkpoint::Identity identity_;
  Clock::time_point last_;
  int64_t cuts_ = 0, failures_ = 0;
  double ms_ = 0;
};

/// A resumed run reads its input again up to the cut, without the modules (the input's own
/// counts and checks are then those of the whole run), and checks that the message after it is
/// the one the cut saw.
void readToCut(InputStream& input, const RunCut& cut, const RunOptions& o) {
  Progress progress("gcslam run --resume: reading to the cut", cut.scans);
  const auto t0 = std::chrono::steady_clock::now();
  int64_t scans = 0;
  for (int64_t i = 0; i < cut.messages_in; ++i) {
    const auto msg = input.next();
    if (!msg)
      throw checkpoint::Refused(input.describe() + " ends after " + std::to_string(i) + " messages, but the run's cut was made after " +
                                std::to_string(cut.messages_in) + ": not the input the run read");
    if (msg->is_scan && o.progress) progress.update(++scans, input.progress());
  }
  if (o.progress) progress.finish(scans);
  GCSLAM_INFO("run", "read the input again to the cut (" << cut.messages_in << " messages) in "
                                                          << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()
                                                          << " s");
}

void checkAfterCut(const Encoded& msg, const RunCut& cut, const InputStream& input) {
  if (msg.utime != cut.next_utime || msg.channel != cut.next_channel)
    throw checkpoint::Refused(input.describe() + ": message " + std::to_string(cut.messages_in) + " is " + msg.channel + " at " +
                              std::to_string(msg.utime) + " us, the run's cut expects " + cut.next_channel + " at " +
                              std::to_string(cut.next_utime) + " us: not the input the run read");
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
/// `cutter`: the run's checkpoint (null: none); `resumed`: the cut a resumed run continues from.
void feedInput(InputStream& input, Stack& s, const RunOptions& o, TimingTable& timing,
               eval::ResourceMonitor& resources, RunSummary& summary, LogRecorder* log, Cutter* cutter,
               const RunCut* resumed) {
  if (resumed) {
    readToCut(input, *resumed, o);
    summary.messages_in = resumed->messages_in;
    summary.scans = resumed->scans;
  }
  bool check_next = resumed && resumed->next_known;
  Progress progress("gcslam run", input.totalScans());
  while (true) {
    if (o.stop && o.stop()) {
      summary.stopped = (o.stop_reason ? o.stop_reason() : std::string("asked to stop")) + " after " +
                        std::to_string(summary.scans) + " scans (" + std::to_string(summary.messages_in) +
                        " input messages)";
      GCSLAM_WARN("run", "stopping: " << summary.stopped << "; finishing what is in flight and writing the outputs");
      // Before the modules finish what is in flight: a resume continues from here.
      if (cutter) cutter->cut(summary, timing, log, nullptr);
      break;
    }
    double input_ms = 0;
    std::optional<Encoded> msg;
    {
      ScopedTimer t(&input_ms);
      msg = input.next();
    }
    if (!msg) break;
    if (check_next) {
      checkAfterCut(*msg, *resumed, input);
      check_next = false;
    } else if (cutter && msg->is_scan && cutter->due()) {
      cutter->cut(summary, timing, log, &*msg);
    }
    if (msg->is_scan) {
      timing.beginScan(summary.scans, msg->utime);
      ++summary.scans;
      resources.sample();
    }
    timing.addInput(input_ms);
    if (log) log->setTime(msg->utime);
    s.lcm.publish(msg->channel, msg->bytes.data(), static_cast<unsigned>(msg->bytes.size()));
    s.settle();
    ++summary.messages_in;
    if (o.progress) progress.update(summary.scans, input.progress());
  }
  for (size_t i = 0; i < s.nodes.size(); ++i) {
    s.onNode(i, [&] { s.nodes[i]->finish(); });
    s.settle();
  }
  for (size_t i = 0; i < s.nodes.size(); ++i) s.onNode(i, [&] { s.nodes[i]->publishStatus(); });
  s.settle();
  if (o.progress) progress.finish(summary.scans);
}

nlohmann::ordered_json statusJson(const InputStream& input, const lcm::StackConfig& sc, const std::vector<std::string>& modules,
                                  const Recorder& recorder, const RunSummary& summary,
                                  const std::vector<RunResume>& resumes) {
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
  if (!sc.runtime.map.empty()) st["session"] = sessionJson(sc.runtime, recorder);
  // Whether the outputs hold the whole input: false after damage or a stop, and why.
  st["complete"] = summary.complete();
  if (!summary.stopped.empty()) st["stopped"] = summary.stopped;
  if (summary.resumable) st["resumable"] = true;  // gcslam run --resume OUT continues it
  // Where the run was resumed (gcslam run --resume): the one difference from a run never stopped.
  if (!resumes.empty()) {
    st["resumes"] = nlohmann::ordered_json::array();
    for (const auto& r : resumes) st["resumes"].push_back({{"at_input_message", r.messages_in}, {"at_scan", r.scans}});
  }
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

/// A session localised in a saved map (`--map`) whose map has its ground truth: the trajectory in
/// the map's frame against the truth, with no fit of its own (the map's fit places it), into
/// metrics.json's "in_map_frame" beside the map's own ATE.
void writeMapFrameEvaluation(const RunOptions& o, const lcm::RuntimeParams& runtime, RunSummary& summary) {
  const fs::path prior(runtime.map), metrics = o.out_dir / "metrics.json";
  if (runtime.map.empty() || !summary.metrics_written || !fs::exists(prior / "gt.tum")) return;
  const fs::path gt = o.gt.empty() ? o.out_dir / "gt.tum" : o.gt;
  try {
    const auto status = nlohmann::json::parse(readFile(o.out_dir / "status.json"));
    if (!status["session"].value("relocalised", false)) {
      GCSLAM_INFO("run", "not placed in the map: the trajectory is in the session's own frame");
      return;
    }
    eval::Evaluation map_own;
    const eval::Evaluation e = eval::evaluateInFrameOf(gt, o.out_dir / "trajectory.tum", prior / "gt.tum",
                                                       prior / "trajectory.tum", eval::EvalOptions{}, &map_own);
    // The largest rotation error: a placement a little turned shows here before the ATE grows.
    double rot_max = 0;
    for (size_t i = 0; i < e.matched.est.size(); ++i)
      rot_max = std::max(rot_max, Eigen::AngleAxisd(e.matched.gt[i].T.linear().transpose() * e.matched.est[i].T.linear()).angle());
    nlohmann::ordered_json m = nlohmann::ordered_json::parse(readFile(metrics));
    m["in_map_frame"] = {{"map", prior.string()},
                         {"rot_max_deg", rot_max * 180 / M_PI},
                         {"map_ate_rmse_m", map_own.ate.stats.rmse},
                         {"ate_rmse_m", e.ate.stats.rmse},
                         {"ate_max_m", e.ate.stats.max},
                         {"poses", e.ate.stats.n}};
    writeFileAtomic(metrics, m.dump(2) + "\n");
    GCSLAM_INFO("run", "in the map's frame: ATE " << e.ate.stats.rmse << " m (max " << e.ate.stats.max
                                                  << " m); the map's own " << map_own.ate.stats.rmse << " m");
  } catch (const std::exception& ex) {
    GCSLAM_WARN("run", "no evaluation in the map's frame: " << ex.what());
  }
}

/// Every output, each written atomically, only after the whole input was processed.
void writeOutputs(const RunOptions& o, const Stack& s, const InputStream& input, const Recorder& recorder,
                  const std::string& timing_csv, const eval::Resources& resources, RunSummary& summary,
                  const std::vector<RunResume>& resumes) {
  writeFileAtomic(o.out_dir / "config_used.yaml", s.config.config.toYaml());
  const auto [source, traj] = recorder.trajectory();
  summary.trajectory_source = source;
  if (traj) {
    writeTum(o.out_dir / "trajectory.tum", *traj);
    writeKitti(o.out_dir / "trajectory_kitti.txt", *traj);
    summary.trajectory_poses = static_cast<int64_t>(traj->size());
    if (source == "path" && !recorder.poses().empty()) {
      writeTum(o.out_dir / "pose.tum", posesInMapFrame(s.config.runtime, recorder));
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
  writeFileAtomic(o.out_dir / "status.json", statusJson(input, s.config, s.modules, recorder, summary, resumes).dump(2) + "\n");
  writeFileAtomic(o.out_dir / "timing.csv", timing_csv);
  writeFileAtomic(o.out_dir / "resources.json", eval::toJson(resources).dump(2) + "\n");
  writeEvaluation(o, input, traj, summary);
  writeMapFrameEvaluation(o, s.config.runtime, summary);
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
  if (!sim::parseSimSpec(o.input)) return;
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

namespace {

/// --resume RUN: the options the run had, from its cut.
RunOptions resumedOptions(const RunOptions& given, const RunCut& cut) {
  RunOptions o = given;
  o.out_dir = given.resume;
  o.config = runConfigFile(given.resume);
  o.overrides.clear();
  o.input = cut.input;
  o.modules = cut.modules;
  o.modules_given = true;
  o.gt = cut.gt;
  o.record = cut.record;
  o.record_channels = cut.record_channels;
  o.checkpoint = true;
  return o;
}

/// An input or file path as the cut keeps it: absolute, so that a resume works from anywhere.
std::string absoluteIfPath(const std::string& p) {
  std::error_code ec;
  if (p.empty() || !fs::exists(p, ec)) return p;
  return fs::absolute(p).lexically_normal().string();
}

/// The part of every cut that does not change during the run.
RunCut cutBase(const RunOptions& o, const Stack& s, const RunCut* resumed) {
  RunCut c;
  c.input = absoluteIfPath(o.input);
  c.modules = s.modules;
  c.gt = o.gt.empty() ? std::string() : absoluteIfPath(o.gt.string());
  c.record = o.record.empty() ? std::string() : fs::absolute(o.record).lexically_normal().string();
  c.record_channels = o.record_channels;
  if (resumed) {
    c.resumes = resumed->resumes;
    c.resumes.push_back({resumed->messages_in, resumed->scans});
  }
  return c;
}

/// Every module from its part of the cut (a resume) or afresh with its checkpoint started.
void resumeNodes(Stack& s, const RunCut* cut) {
  if (cut && cut->modules != s.modules)
    throw checkpoint::Refused("the run's cut holds the modules of another run");
  for (size_t i = 0; i < s.nodes.size(); ++i) {
    lcm::ResumeReport r;
    s.onNode(i, [&] { r = s.nodes[i]->resume(cut ? &cut->parts[i] : nullptr); });
    if (cut) GCSLAM_INFO(s.modules[i], r.summary << " in " << r.ms << " ms");
  }
}

}  // namespace

RunSummary runOffline(const RunOptions& given) {
  std::optional<RunCut> resumed;
  std::string session;
  if (!given.resume.empty()) {
    resumed = readRunCut(given.resume, &session);
    GCSLAM_INFO("run", "resuming " << given.resume.string() << " from its cut after " << resumed->scans << " scans ("
                                   << resumed->messages_in << " input messages)");
  }
  const RunOptions o = resumed ? resumedOptions(given, *resumed) : given;
  const bool checkpointing = o.checkpoint && !o.out_dir.empty();
  if (!resumed && !o.out_dir.empty()) refuseEarlierCheckpoint(o);
  if (checkpointing && !resumed) session = checkpoint::newSessionId();
  Stack stack;
  setUp(o, stack, checkpointing ? session : std::string());
  Recorder recorder(stack.lcm, stack.config.channels);
  if (resumed) recorder.restore(resumed->recorder, runCutFile(o.out_dir).string() + " (the recorder)");
  auto input = openInput(o.input, stack.config, replayedOutputs(stack));
  fs::create_directories(o.out_dir);
  if (checkpointing && !resumed) startCheckpoint(o, stack, session);
  if (checkpointing) resumeNodes(stack, resumed ? &*resumed : nullptr);
  std::unique_ptr<LogRecorder> log;
  if (!o.record.empty()) {
    if (o.record.has_parent_path()) fs::create_directories(o.record.parent_path());
    log = std::make_unique<LogRecorder>(stack.lcm, o.record, o.record_channels, resumed ? &*resumed : nullptr,
                                        checkpointing);
  }
  const std::string names = stack.modules.empty() ? std::string("none") : [&] {
    std::string s;
    for (const auto& m : stack.modules) s += (s.empty() ? "" : ",") + m;
    return s;
  }();
  GCSLAM_INFO("run", "input: " << input->describe() << "; modules: " << names);

  RunSummary summary;
  if (resumed) {
    summary.resumed_at_messages = resumed->messages_in;
    summary.resumed_at_scans = resumed->scans;
  }
  eval::ResourceMonitor resources;
  TimingTable timing(stack.modules, stack.busyClocks(), resumed ? resumed->timing_csv : std::string());
  const RunCut base = cutBase(o, stack, resumed ? &*resumed : nullptr);
  std::unique_ptr<Cutter> cutter;
  if (checkpointing) cutter = std::make_unique<Cutter>(o, stack, recorder, session, base);
  feedInput(*input, stack, o, timing, resources, summary, log.get(), cutter.get(), resumed ? &*resumed : nullptr);
  if (log) summary.recorded = log->close();
  summary.damage = input->damage();
  if (cutter) {
    summary.cuts = cutter->cuts();
    summary.cut_ms_mean = cutter->msMean();
    summary.resumable = !summary.stopped.empty() && summary.cuts > 0;
    GCSLAM_INFO("run", "checkpoint: " << summary.cuts << " cuts, " << summary.cut_ms_mean << " ms each"
                                      << (cutter->failures() ? ", " + std::to_string(cutter->failures()) + " not written" : ""));
  }
  writeOutputs(o, stack, *input, recorder, timing.finish(), resources.finish(), summary, base.resumes);
  // The modules are done, their outputs and checkpoints on disk. They go before the map's
  // evaluation, which reads map.bt back: beside the mapping's own tree, the park's process
  // peaked 190 MiB above the peak resources.json had just recorded.
  for (size_t i = 0; i < stack.nodes.size(); ++i) stack.onNode(i, [&] { stack.nodes[i]->drainCheckpoint(); });
  stack.close();
  writeMapAccuracy(o, stack, summary);
  // The whole input read: nothing to resume. A stopped run keeps its checkpoint for --resume.
  if (checkpointing && summary.stopped.empty()) {
    std::error_code ec;
    fs::remove_all(lcm::checkpointDir(o.out_dir), ec);
  }
  if (summary.stopped.empty()) {
    throwIfNothingToMap(*input, summary);
    extendMap(stack.config.runtime, o.out_dir);
  }
  return summary;
}

}  // namespace gcslam::runtime
