#include "gcslam/runtime/input.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "gcslam/lcm/convert.hpp"
#include "gcslam/common/lcm_log.hpp"
#include "gcslam/lcm/wire.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/io/rawlog.hpp"
#include "gcslam/io/read_ahead.hpp"
#include "gcslam/io/ros2bag.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/simulator/simulator.hpp"

namespace gcslam::runtime {
namespace fs = std::filesystem;

namespace {

template <class Msg>
std::vector<uint8_t> encodeMsg(const Msg& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

/// |a - b| without overflow, saturated.
uint64_t distance(int64_t a, int64_t b) {
  return a > b ? static_cast<uint64_t>(a) - static_cast<uint64_t>(b)
               : static_cast<uint64_t>(b) - static_cast<uint64_t>(a);
}

template <class Msg>
std::optional<SensorEvent> decodeSensor(const std::vector<uint8_t>& data, std::string* error) {
  const auto check = gcslam::lcm::wire::check<Msg>(data.data(), static_cast<int64_t>(data.size()));
  if (!check.ok) {
    *error = check.error;
    return std::nullopt;
  }
  Msg m;
  if (m.decode(data.data(), 0, static_cast<int>(data.size())) < 0) {
    *error = "does not decode";
    return std::nullopt;
  }
  try {
    return SensorEvent(lcm::fromLcmUnchecked(m));
  } catch (const std::exception& e) {
    *error = e.what();
    return std::nullopt;
  }
}

/// Replays the input channels of an LCM log in log order, validated like every input, and the
/// channels of `also` as they are (other channels are skipped). Read by LcmLogReader: a damaged
/// event is stepped over, the rest of the log kept.
class LcmLogInput : public ValidatingInput {
 public:
  LcmLogInput(const fs::path& path, const lcm::Channels& ch, const std::map<std::string, std::string>& also,
              int64_t max_gap_us, uint64_t max_event_bytes)
      : ValidatingInput(ch, max_gap_us), path_(path), reader_(path, max_event_bytes) {
    kinds_ = {{ch.lidar, "lidar"}, {ch.imu, "imu"}, {ch.wheel, "wheel"}, {ch.gps, "gps"}};
    kinds_.insert(also.begin(), also.end());
  }
  double progress() const override {
    return reader_.size() ? std::clamp(static_cast<double>(reader_.position()) / reader_.size(), 0.0, 1.0)
                          : -1;
  }
  std::string describe() const override { return "LCM log " + path_.string(); }
  std::map<std::string, int64_t> unused() const override { return unused_; }

 protected:
  std::optional<Pulled> pull() override {
    while (auto e = reader_.next()) {
      auto k = kinds_.find(e->channel);
      if (k == kinds_.end()) {
        ++unused_["channel " + e->channel];
        continue;
      }
      Pulled p;
      p.kind = k->second;
      p.log_utime = e->timestamp;
      std::string error;
      const auto& ch = channels();
      if (e->channel == ch.lidar) p.event = decodeSensor<gcslam::lidar_scan_t>(e->data, &error);
      else if (e->channel == ch.imu) p.event = decodeSensor<gcslam::imu_t>(e->data, &error);
      else if (e->channel == ch.wheel) p.event = decodeSensor<gcslam::wheel_odom_t>(e->data, &error);
      else if (e->channel == ch.gps) p.event = decodeSensor<gcslam::gps_fix_t>(e->data, &error);
      else p.passthrough = Encoded{e->timestamp, e->channel, std::move(e->data), false};
      if (!p.event && !p.passthrough) {
        reject(p.kind + ": message does not decode",
               "message on " + e->channel + " at byte " + std::to_string(e->offset) + ": " + error);
        continue;
      }
      return p;
    }
    return std::nullopt;
  }
  std::vector<InputDamage> readerDamage() const override { return reader_.damage(); }

 private:
  fs::path path_;
  LcmLogReader reader_;
  std::map<std::string, std::string> kinds_;
  std::map<std::string, int64_t> unused_;
};

}  // namespace

bool isLcmLog(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  uint8_t b[4] = {0, 0, 0, 0};
  if (!in.read(reinterpret_cast<char*>(b), 4)) return false;
  return b[0] == 0xED && b[1] == 0xA1 && b[2] == 0xDA && b[3] == 0x01;
}

namespace {

/// The part of an input from `start_s` after its first message, for `duration_s` (0: to the
/// end): `runtime.input_start_s` and `input_duration_s` (a recording split into sessions).
class WindowedInput : public InputStream {
 public:
  WindowedInput(std::unique_ptr<InputStream> in, double start_s, double duration_s)
      : in_(std::move(in)), start_(secondsToUtime(start_s)), end_(duration_s > 0 ? secondsToUtime(start_s + duration_s) : -1) {}
  std::optional<Encoded> next() override {
    while (auto m = in_->next()) {
      if (first_ < 0) first_ = m->utime;
      const int64_t since = m->utime - first_;
      if (end_ >= 0 && since > end_) return std::nullopt;
      if (since < start_) continue;
      return m;
    }
    return std::nullopt;
  }
  double progress() const override { return in_->progress(); }
  std::string describe() const override {
    std::ostringstream ss;
    ss << in_->describe() << ", from " << start_ / 1e6 << " s";
    if (end_ >= 0) ss << " to " << end_ / 1e6 << " s";
    return ss.str();
  }
  std::map<std::string, int64_t> rejected() const override { return in_->rejected(); }
  /// What was read, the skipped part included.
  std::map<std::string, int64_t> counts() const override { return in_->counts(); }
  std::map<std::string, std::map<std::string, int64_t>> timing() const override { return in_->timing(); }
  std::vector<InputDamage> damage() const override { return in_->damage(); }
  std::map<std::string, int64_t> unused() const override { return in_->unused(); }
  std::optional<std::vector<StampedPose>> groundTruth() const override { return in_->groundTruth(); }
  std::map<std::string, double> truth() const override { return in_->truth(); }

 private:
  std::unique_ptr<InputStream> in_;
  int64_t start_, end_, first_ = -1;
};

std::unique_ptr<InputStream> openWhole(const std::string& spec, const lcm::StackConfig& stack,
                                       const std::map<std::string, std::string>& also_from_logs);

}  // namespace

std::unique_ptr<InputStream> openInput(const std::string& spec, const lcm::StackConfig& stack,
                                       const std::map<std::string, std::string>& also_from_logs) {
  auto in = openWhole(spec, stack, also_from_logs);
  const double start = stack.runtime.input_start_s, duration = stack.runtime.input_duration_s;
  if (start <= 0 && duration <= 0) return in;
  return std::make_unique<WindowedInput>(std::move(in), start, duration);
}

namespace {

std::unique_ptr<InputStream> openWhole(const std::string& spec, const lcm::StackConfig& stack,
                                       const std::map<std::string, std::string>& also_from_logs) {
  const lcm::Channels& channels = stack.channels;
  const int64_t gap = secondsToUtime(stack.runtime.max_input_gap_s);
  if (const auto sim_spec = sim::parseSimSpec(spec)) {
    auto p = sim::ScenarioParams::fromYaml(stack.config.section("simulator"), sim_spec->scenario);
    sim_spec->applyTo(p);
    return std::make_unique<EventInput>(std::make_unique<sim::Simulator>(p), channels, gap);
  }
  const fs::path p(spec);
  if (!fs::exists(p))
    throw std::runtime_error("input " + spec + " does not exist (expected a rawlog, an LCM log, "
                             "a KITTI raw drive folder, a ROS 1 or ROS 2 bag or sim:<scenario>)");
  if (io::bagKind(p) != io::BagKind::None) {
    const lcm::RuntimeParams& r = stack.runtime;
    const Eigen::Isometry3d T = r.bag_T_body_lidar.empty() ? Eigen::Isometry3d::Identity()
                                                           : parseExtrinsic(r.bag_T_body_lidar, "runtime.bag_T_body_lidar");
    return std::make_unique<EventInput>(
        io::openBag(p, {r.bag_lidar, r.bag_imu, r.bag_gps, r.bag_odom}, T, r.maxRecordBytes()), channels, gap);
  }
  if (fs::is_directory(p))
    return std::make_unique<EventInput>(std::make_unique<io::KittiSource>(p), channels, gap);
  if (isLcmLog(p))
    return std::make_unique<LcmLogInput>(p, channels, also_from_logs, gap, stack.runtime.maxRecordBytes());
  return std::make_unique<EventInput>(
      std::make_unique<io::RawlogReader>(p, stack.runtime.maxRecordBytes()), channels, gap);
}

}  // namespace

ValidatingInput::ValidatingInput(lcm::Channels channels, int64_t max_gap_us)
    : channels_(std::move(channels)), max_gap_us_(max_gap_us) {}

Encoded ValidatingInput::encode(const SensorEvent& e, const lcm::Channels& ch) {
  struct Enc {
    const lcm::Channels& ch;
    Encoded operator()(const LidarScan& s) const {
      return {s.utime, ch.lidar, encodeMsg(lcm::toLcm(s)), true};
    }
    Encoded operator()(const ImuSample& s) const {
      return {s.utime, ch.imu, encodeMsg(lcm::toLcm(s)), false};
    }
    Encoded operator()(const WheelOdom& w) const {
      return {w.utime, ch.wheel, encodeMsg(lcm::toLcm(w)), false};
    }
    Encoded operator()(const GpsFix& f) const {
      return {f.utime, ch.gps, encodeMsg(lcm::toLcm(f)), false};
    }
  };
  return std::visit(Enc{ch}, e);
}

void ValidatingInput::reject(const std::string& reason, const std::string& detail) {
  ++rejected_[reason];
  if (throttle_.ready()) GCSLAM_WARN("input", describe() << ": " << detail << ", dropped");
}

std::optional<Encoded> ValidatingInput::next() {
  while (ready_.empty()) {
    if (ended_) return std::nullopt;
    std::optional<Pulled> p;
    try {
      p = pull();
    } catch (const io::DamagedInput& d) {
      fatal_damage_.push_back(d.damage);
      GCSLAM_WARN("input", d.damage.describe() << "; the input ends here, what came before is kept");
    }
    if (!p) {
      ended_ = true;
      // A last event far from everything before it has no neighbour to confirm it.
      if (suspect_) {
        if (last_utime_) dropOutlier(*suspect_);
        else accept(*suspect_);
        suspect_.reset();
      }
      release();
      continue;
    }
    if (p->passthrough) {
      Item it{std::move(*p->passthrough), p->kind, /*timed=*/false, 0};
      if (suspect_) behind_suspect_.push_back(std::move(it));
      else accept(std::move(it));
      continue;
    }
    SensorEvent& e = *p->event;
    const std::string kind = eventKind(e);
    int64_t removed = 0;
    const std::string problem = checkEvent(e, &removed);
    if (removed > 0) rejected_["lidar_non_finite_points"] += removed;
    if (!problem.empty()) {
      reject(kind + ": " + problem, kind + " at t=" + std::to_string(eventUtime(e)) + " us: " + problem);
      continue;
    }
    Item it{encode(e, channels_), kind, /*timed=*/true, eventUtime(e)};
    if (p->log_utime) it.msg.utime = *p->log_utime;
    offer(std::move(it));
  }
  Encoded out = std::move(ready_.front());
  ready_.pop_front();
  return out;
}

void ValidatingInput::offer(Item item) {
  const auto tolerance = static_cast<uint64_t>(max_gap_us_);
  const bool near_last = last_utime_ && distance(item.sensor_utime, *last_utime_) <= tolerance;
  if (!suspect_) {
    if (near_last) accept(std::move(item));
    else suspect_ = std::move(item);  // the first event, or a jump: wait for the next one
    return;
  }
  if (near_last) {
    // Back where the stream was: the held event alone was wrong.
    dropOutlier(*suspect_);
    suspect_.reset();
    release();
    accept(std::move(item));
  } else if (distance(item.sensor_utime, suspect_->sensor_utime) <= tolerance) {
    // The next event confirms the jump: a gap (or the stream's first events).
    Item s = std::move(*suspect_);
    suspect_.reset();
    accept(std::move(s));
    release();
    accept(std::move(item));
  } else {
    dropOutlier(*suspect_);
    release();
    suspect_ = std::move(item);
  }
}

void ValidatingInput::accept(Item item) {
  if (!item.timed) {
    ++counts_[item.kind];
    ready_.push_back(std::move(item.msg));
    return;
  }
  auto& mon = monitors_.try_emplace(item.kind, max_gap_us_).first->second;
  const auto verdict = mon.check(item.sensor_utime);
  if (verdict == TimestampMonitor::Verdict::Rewind || verdict == TimestampMonitor::Verdict::Duplicate) {
    reject(item.kind + ": timestamp " + toString(verdict),
           item.kind + " timestamp " + toString(verdict) + " at t=" + std::to_string(item.sensor_utime) + " us");
    return;
  }
  if (verdict == TimestampMonitor::Verdict::Gap && throttle_.ready())
    GCSLAM_WARN("input", describe() << ": " << item.kind << " gap before t=" << item.sensor_utime << " us");
  last_utime_ = item.sensor_utime;
  ++counts_[item.kind];
  ready_.push_back(std::move(item.msg));
}

void ValidatingInput::dropOutlier(const Item& item) {
  ++outliers_[item.kind];
  reject(item.kind + ": timestamp outlier",
         item.kind + " at t=" + std::to_string(item.sensor_utime) +
             " us is far from the events before and after it (timestamp outlier)");
}

void ValidatingInput::release() {
  for (auto& it : behind_suspect_) accept(std::move(it));
  behind_suspect_.clear();
}

std::map<std::string, std::map<std::string, int64_t>> ValidatingInput::timing() const {
  std::map<std::string, std::map<std::string, int64_t>> out;
  for (const auto& [kind, m] : monitors_)
    out[kind] = {{"rewinds", m.rewinds()}, {"duplicates", m.duplicates()}, {"gaps", m.gaps()}};
  for (const auto& [kind, n] : outliers_) out[kind]["outliers"] = n;
  return out;
}

std::vector<InputDamage> ValidatingInput::damage() const {
  std::vector<InputDamage> d = readerDamage();
  d.insert(d.end(), fatal_damage_.begin(), fatal_damage_.end());
  return d;
}

EventInput::EventInput(std::unique_ptr<io::EventSource> src, lcm::Channels channels, int64_t max_gap_us)
    : ValidatingInput(std::move(channels), max_gap_us), src_(std::make_unique<io::ReadAhead>(std::move(src))) {}

std::optional<ValidatingInput::Pulled> EventInput::pull() {
  auto e = src_->next();
  if (!e) return std::nullopt;
  Pulled p;
  p.event = std::move(*e);
  return p;
}

Progress::Progress(std::string label, int64_t total_scans)
    : label_(std::move(label)), total_(total_scans), tty_(::isatty(STDERR_FILENO) == 1) {
  start_ = last_ = std::chrono::steady_clock::now();
}

void Progress::update(int64_t scans, double fraction) {
  const auto now = std::chrono::steady_clock::now();
  const double since_last = std::chrono::duration<double>(now - last_).count();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  if (total_ > 0) fraction = static_cast<double>(scans) / total_;
  if (tty_) {
    if (since_last < 0.2) return;
  } else if (since_last < 10.0 && fraction - last_plain_fraction_ < 0.1) {
    return;
  }
  last_ = now;
  last_plain_fraction_ = fraction;
  const double rate = elapsed > 0 ? scans / elapsed : 0;
  const double eta = fraction > 0.001 ? elapsed * (1 - fraction) / fraction : -1;
  char line[256];
  if (tty_) {
    const int width = 30, filled = static_cast<int>(std::clamp(fraction, 0.0, 1.0) * width);
    std::string bar(filled, '#');
    bar.resize(width, '.');
    std::snprintf(line, sizeof line, "\r%s [%s] %5.1f%%  %lld scans  %.1f scans/s  ETA %s   ",
                  label_.c_str(), bar.c_str(), 100 * std::max(0.0, fraction),
                  static_cast<long long>(scans), rate, formatDuration(eta).c_str());
  } else {
    std::snprintf(line, sizeof line, "%s: %.0f%%, %lld scans, %.1f scans/s, ETA %s\n",
                  label_.c_str(), 100 * std::max(0.0, fraction), static_cast<long long>(scans),
                  rate, formatDuration(eta).c_str());
  }
  std::fputs(line, stderr);
}

void Progress::finish(int64_t scans) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::fprintf(stderr, "%s%s: done, %lld scans in %s (%.1f scans/s)\n", tty_ ? "\r\033[K" : "",
               label_.c_str(), static_cast<long long>(scans), formatDuration(elapsed).c_str(),
               elapsed > 0 ? scans / elapsed : 0.0);
}

io::ImportSummary writeRawlogWithProgress(io::EventSource& src, const fs::path& out,
                                          const std::string& label, bool show_progress) {
  Progress progress(label, src.totalScans());
  auto summary = io::writeRawlog(src, out, [&](int64_t scans, double fraction) {
    if (show_progress) progress.update(scans, fraction);
  });
  if (show_progress) progress.finish(summary.scans);
  return summary;
}

}  // namespace gcslam::runtime
