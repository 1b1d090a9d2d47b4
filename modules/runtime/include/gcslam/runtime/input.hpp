#pragma once
// Opening an input for `gcslam run` and `gcslam-player`, and turning its events into encoded
// LCM messages on the configured channels.
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/validate.hpp"
#include "gcslam/io/event_source.hpp"
#include "gcslam/common/stack_config.hpp"
#include "gcslam/io/import.hpp"

namespace gcslam::runtime {

/// One encoded message ready to publish.
struct Encoded {
  int64_t utime = 0;  ///< [us] time of the message (log time for LCM logs)
  std::string channel;
  std::vector<uint8_t> bytes;
  bool is_scan = false;
};

/// A uniform stream of encoded input messages: rawlog, KITTI drive or LCM log.
class InputStream {
 public:
  virtual ~InputStream() = default;
  virtual std::optional<Encoded> next() = 0;
  virtual double progress() const = 0;
  virtual int64_t totalScans() const { return -1; }
  virtual std::string describe() const = 0;
  /// Events that failed validation (name -> count); they are not published.
  virtual std::map<std::string, int64_t> rejected() const { return {}; }
  /// Per kind: number of events published.
  virtual std::map<std::string, int64_t> counts() const = 0;
  /// Timestamp rewinds, duplicates and gaps seen per kind.
  virtual std::map<std::string, std::map<std::string, int64_t>> timing() const { return {}; }
  /// The input's own ground truth or reference trajectory, if it has one.
  virtual std::optional<std::vector<StampedPose>> groundTruth() const { return std::nullopt; }
  /// The input's other truths (io::EventSource::truth), empty if none.
  virtual std::map<std::string, double> truth() const { return {}; }
};

/// True if the file starts with the LCM log sync word.
bool isLcmLog(const std::filesystem::path& path);

/// Opens `sim:NAME[?seed=N&duration=S]` (the simulator, with the config's `simulator`
/// section), a KITTI drive directory, an LCM log or a rawlog (by content, not by name), for the
/// stack's channels. An LCM log replays the input channels and those of `also_from_logs`
/// (channel -> kind: a recorded front-end's outputs for a back-end run without it). Throws
/// std::runtime_error naming the input when it is none of these.
std::unique_ptr<InputStream> openInput(const std::string& spec, const StackConfig& stack,
                                       const std::map<std::string, std::string>& also_from_logs = {});

/// Validates and encodes the events of any EventSource.
class EventInput : public InputStream {
 public:
  EventInput(std::unique_ptr<io::EventSource> src, Channels channels, int64_t max_gap_us);
  std::optional<Encoded> next() override;
  double progress() const override { return src_->progress(); }
  int64_t totalScans() const override { return src_->totalScans(); }
  std::string describe() const override { return src_->describe(); }
  std::map<std::string, int64_t> rejected() const override { return rejected_; }
  std::map<std::string, int64_t> counts() const override { return counts_; }
  std::map<std::string, std::map<std::string, int64_t>> timing() const override;
  std::optional<std::vector<StampedPose>> groundTruth() const override { return src_->groundTruth(); }
  std::map<std::string, double> truth() const override { return src_->truth(); }
  /// Encodes one event (exposed for the benchmarks).
  static Encoded encode(const SensorEvent& e, const Channels& channels);

 private:
  std::unique_ptr<io::EventSource> src_;
  Channels channels_;
  int64_t max_gap_us_;
  std::map<std::string, TimestampMonitor> monitors_;
  std::map<std::string, int64_t> rejected_, counts_;
  log::Throttle throttle_{5.0};
};

/// Terminal progress: a redrawn bar (scans/s, ETA) on a terminal, plain lines otherwise.
class Progress {
 public:
  Progress(std::string label, int64_t total_scans);
  void update(int64_t scans, double fraction);
  void finish(int64_t scans);

 private:
  std::string label_;
  int64_t total_;
  bool tty_;
  std::chrono::steady_clock::time_point start_, last_;
  double last_plain_fraction_ = 0;
};

/// Writes `src` into the rawlog `out` (atomically), with a progress display labelled `label`
/// when `show_progress` (the `gcslam sim` and `gcslam import` commands).
io::ImportSummary writeRawlogWithProgress(io::EventSource& src, const std::filesystem::path& out,
                                          const std::string& label, bool show_progress);

}  // namespace gcslam::runtime
