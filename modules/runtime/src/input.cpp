#include "gcslam/runtime/input.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/io/rawlog.hpp"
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

/// Replays the input channels of an LCM log in log order (other channels are skipped).
class LcmLogInput : public InputStream {
 public:
  LcmLogInput(const fs::path& path, const Channels& ch, const std::map<std::string, std::string>& also)
      : path_(path), log_(path.string(), "r"), size_(fs::file_size(path)) {
    if (!log_.good()) throw std::runtime_error("cannot open LCM log " + path.string());
    kinds_ = {{ch.lidar, "lidar"}, {ch.imu, "imu"}, {ch.wheel, "wheel"}, {ch.gps, "gps"}};
    kinds_.insert(also.begin(), also.end());
    scan_channel_ = ch.lidar;
  }
  std::optional<Encoded> next() override {
    while (const lcm::LogEvent* e = log_.readNextEvent()) {
      auto k = kinds_.find(e->channel);
      if (k == kinds_.end()) {
        ++counts_["skipped_other_channels"];
        continue;
      }
      ++counts_[k->second];
      if (k->second == "lidar") ++scans_;
      pos_ = std::ftell(log_.getFilePtr());
      Encoded out;
      out.utime = e->timestamp;
      out.channel = e->channel;
      out.is_scan = e->channel == scan_channel_;
      const auto* d = static_cast<const uint8_t*>(e->data);
      out.bytes.assign(d, d + e->datalen);
      return out;
    }
    pos_ = static_cast<long>(size_);
    return std::nullopt;
  }
  double progress() const override {
    return size_ ? std::clamp(static_cast<double>(pos_) / size_, 0.0, 1.0) : -1;
  }
  std::string describe() const override { return "LCM log " + path_.string(); }
  std::map<std::string, int64_t> counts() const override { return counts_; }

 private:
  fs::path path_;
  lcm::LogFile log_;
  uintmax_t size_;
  long pos_ = 0;
  int64_t scans_ = 0;
  std::map<std::string, std::string> kinds_;
  std::string scan_channel_;
  std::map<std::string, int64_t> counts_;
};

std::string validate(SensorEvent& e, int64_t* removed_points) {
  struct V {
    int64_t* removed;
    std::string operator()(LidarScan& s) const {
      std::string h = checkScanHeader(s);
      if (!h.empty()) return h;
      *removed = static_cast<int64_t>(removeNonFinitePoints(s));
      if (s.points.empty()) return "scan without finite points";
      return {};
    }
    std::string operator()(ImuSample& s) const { return checkImu(s); }
    std::string operator()(WheelOdom& w) const { return checkWheel(w); }
    std::string operator()(GpsFix& f) const { return checkGps(f); }
  };
  return std::visit(V{removed_points}, e);
}

}  // namespace

bool isLcmLog(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  uint8_t b[4] = {0, 0, 0, 0};
  if (!in.read(reinterpret_cast<char*>(b), 4)) return false;
  return b[0] == 0xED && b[1] == 0xA1 && b[2] == 0xDA && b[3] == 0x01;
}

std::unique_ptr<InputStream> openInput(const std::string& spec, const StackConfig& stack,
                                       const std::map<std::string, std::string>& also_from_logs) {
  const Channels& channels = stack.channels;
  const int64_t gap = secondsToUtime(stack.runtime.max_input_gap_s);
  std::string scenario;
  std::optional<uint32_t> seed;
  std::optional<double> duration;
  if (sim::parseSimSpec(spec, &scenario, &seed, &duration)) {
    auto p = sim::ScenarioParams::fromYaml(stack.config.section("simulator"), scenario);
    if (seed) p.seed = *seed;
    if (duration) p.duration_s = *duration;
    return std::make_unique<EventInput>(std::make_unique<sim::Simulator>(p), channels, gap);
  }
  const fs::path p(spec);
  if (!fs::exists(p))
    throw std::runtime_error("input " + spec + " does not exist (expected a rawlog, an LCM log, "
                             "a KITTI raw drive folder or sim:<scenario>)");
  if (fs::is_directory(p))
    return std::make_unique<EventInput>(std::make_unique<io::KittiSource>(p), channels, gap);
  if (isLcmLog(p)) return std::make_unique<LcmLogInput>(p, channels, also_from_logs);
  return std::make_unique<EventInput>(std::make_unique<io::RawlogReader>(p), channels, gap);
}

EventInput::EventInput(std::unique_ptr<io::EventSource> src, Channels channels,
                       int64_t max_gap_us)
    : src_(std::move(src)), channels_(std::move(channels)), max_gap_us_(max_gap_us) {}

Encoded EventInput::encode(const SensorEvent& e, const Channels& ch) {
  struct Enc {
    const Channels& ch;
    Encoded operator()(const LidarScan& s) const {
      return {s.utime, ch.lidar, encodeMsg(toLcm(s)), true};
    }
    Encoded operator()(const ImuSample& s) const {
      return {s.utime, ch.imu, encodeMsg(toLcm(s)), false};
    }
    Encoded operator()(const WheelOdom& w) const {
      return {w.utime, ch.wheel, encodeMsg(toLcm(w)), false};
    }
    Encoded operator()(const GpsFix& f) const {
      return {f.utime, ch.gps, encodeMsg(toLcm(f)), false};
    }
  };
  return std::visit(Enc{ch}, e);
}

std::optional<Encoded> EventInput::next() {
  while (auto e = src_->next()) {
    const std::string kind = eventKind(*e);
    int64_t removed = 0;
    const std::string problem = validate(*e, &removed);
    if (removed > 0) rejected_["lidar_non_finite_points"] += removed;
    if (!problem.empty()) {
      ++rejected_[kind + ": " + problem];
      if (throttle_.ready())
        GCSLAM_WARN("input", src_->describe() << ": " << kind << " at t=" << eventUtime(*e)
                                              << " us rejected: " << problem);
      continue;
    }
    auto& mon = monitors_.try_emplace(kind, max_gap_us_).first->second;
    const auto verdict = mon.check(eventUtime(*e));
    if (verdict == TimestampMonitor::Verdict::Rewind ||
        verdict == TimestampMonitor::Verdict::Duplicate) {
      ++rejected_[kind + ": timestamp " + toString(verdict)];
      if (throttle_.ready())
        GCSLAM_WARN("input", src_->describe() << ": " << kind << " timestamp " << toString(verdict)
                                              << " at t=" << eventUtime(*e) << " us, dropped");
      continue;
    }
    if (verdict == TimestampMonitor::Verdict::Gap && throttle_.ready())
      GCSLAM_WARN("input", src_->describe() << ": " << kind << " gap before t=" << eventUtime(*e)
                                            << " us");
    ++counts_[kind];
    return encode(*e, channels_);
  }
  return std::nullopt;
}

std::map<std::string, std::map<std::string, int64_t>> EventInput::timing() const {
  std::map<std::string, std::map<std::string, int64_t>> out;
  for (const auto& [kind, m] : monitors_)
    out[kind] = {{"rewinds", m.rewinds()}, {"duplicates", m.duplicates()}, {"gaps", m.gaps()}};
  return out;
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
