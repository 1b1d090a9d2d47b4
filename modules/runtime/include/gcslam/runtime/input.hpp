#pragma once
// Opening an input for `gcslam run` and `gcslam-player`, and turning its events into encoded
// LCM messages on the configured channels.
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <deque>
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
#include "gcslam/lcm/stack_config.hpp"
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
  /// Events that failed validation (reason -> count); they are not published.
  virtual std::map<std::string, int64_t> rejected() const { return {}; }
  /// Per kind: number of events published.
  virtual std::map<std::string, int64_t> counts() const = 0;
  /// Timestamp rewinds, duplicates, outliers and gaps seen per kind.
  virtual std::map<std::string, std::map<std::string, int64_t>> timing() const { return {}; }
  /// Where the input was damaged, in input order (empty: intact). What came before is kept.
  virtual std::vector<InputDamage> damage() const { return {}; }
  /// Records of the input that the stack does not use, by class or type name.
  virtual std::map<std::string, int64_t> unused() const { return {}; }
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
std::unique_ptr<InputStream> openInput(const std::string& spec, const lcm::StackConfig& stack,
                                       const std::map<std::string, std::string>& also_from_logs = {});

/// The validation layer every recorded input goes through (rawlog, KITTI, ROS bag, LCM log):
///   - each sensor event's content is checked (validate.hpp): a bad one is dropped and counted
///     by reason, non-finite points are removed from a scan;
///   - a timestamp far (more than the gap tolerance) from both the last accepted one and the
///     next event's is an outlier and dropped alone; a jump the next event confirms is a gap;
///   - per sensor, a rewind or a duplicate is dropped;
///   - damage the reader reports (io::DamagedInput) ends the input with what came before.
/// Subclasses only pull events; messages of other channels (replayed outputs) pass through in
/// order.
class ValidatingInput : public InputStream {
 public:
  ValidatingInput(lcm::Channels channels, int64_t max_gap_us);
  std::optional<Encoded> next() final;
  std::map<std::string, int64_t> rejected() const override { return rejected_; }
  std::map<std::string, int64_t> counts() const override { return counts_; }
  std::map<std::string, std::map<std::string, int64_t>> timing() const override;
  std::vector<InputDamage> damage() const override;
  /// Encodes one event (exposed for the benchmarks).
  static Encoded encode(const SensorEvent& e, const lcm::Channels& ch);

 protected:
  /// A sensor event to validate, or a message passed through as it is (with its kind).
  struct Pulled {
    std::optional<SensorEvent> event;
    std::optional<Encoded> passthrough;
    std::string kind;
    std::optional<int64_t> log_utime;  ///< the event's log time, kept as Encoded::utime
  };
  /// The next record; nullopt at the end. May throw io::DamagedInput.
  virtual std::optional<Pulled> pull() = 0;
  /// Damage the reader stepped over (it went on reading).
  virtual std::vector<InputDamage> readerDamage() const { return {}; }
  /// Counts a record dropped for `reason` and warns (throttled), naming the input.
  void reject(const std::string& reason, const std::string& detail);
  const lcm::Channels& channels() const { return channels_; }

 private:
  struct Item {
    Encoded msg;
    std::string kind;
    bool timed = false;  ///< a sensor event, whose time is checked
    int64_t sensor_utime = 0;
  };
  void offer(Item item);
  void accept(Item item);
  void dropOutlier(const Item& item);
  void release();

  lcm::Channels channels_;
  int64_t max_gap_us_;
  std::deque<Encoded> ready_;
  std::optional<Item> suspect_;
  std::vector<Item> behind_suspect_;
  std::optional<int64_t> last_utime_;
  bool ended_ = false;
  std::vector<InputDamage> fatal_damage_;
  std::map<std::string, TimestampMonitor> monitors_;
  std::map<std::string, int64_t> outliers_;
  std::map<std::string, int64_t> rejected_, counts_;
  log::Throttle throttle_{5.0};
};

/// Validates and encodes the events of any EventSource, read on a thread of its own ahead of the
/// stack (io::ReadAhead).
class EventInput : public ValidatingInput {
 public:
  EventInput(std::unique_ptr<io::EventSource> src, lcm::Channels channels, int64_t max_gap_us);
  double progress() const override { return src_->progress(); }
  int64_t totalScans() const override { return src_->totalScans(); }
  std::string describe() const override { return src_->describe(); }
  std::map<std::string, int64_t> unused() const override { return src_->unused(); }
  std::optional<std::vector<StampedPose>> groundTruth() const override { return src_->groundTruth(); }
  std::map<std::string, double> truth() const override { return src_->truth(); }

 protected:
  std::optional<Pulled> pull() override;
  std::vector<InputDamage> readerDamage() const override { return src_->damage(); }

 private:
  std::unique_ptr<io::EventSource> src_;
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
