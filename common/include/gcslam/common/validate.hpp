#pragma once
// Input validation shared by every node and importer: bad sensor data is reported and dropped,
// never allowed to crash a module or poison an estimate.
#include <cstdint>
#include <string>

#include "gcslam/common/types.hpp"

namespace gcslam {

/// Removes points with a non-finite coordinate, intensity or time. Returns how many it removed.
size_t removeNonFinitePoints(LidarScan& scan);

/// Empty string if the sample is usable, else what is wrong with it.
std::string checkImu(const ImuSample& s);
std::string checkGps(const GpsFix& f);
std::string checkWheel(const WheelOdom& w);
/// Checks the header of a scan (time, duration, extrinsic); points are checked separately.
std::string checkScanHeader(const LidarScan& s);

/// Watches the timestamps of one stream for rewinds, duplicates and gaps.
class TimestampMonitor {
 public:
  enum class Verdict { Ok, First, Duplicate, Rewind, Gap };
  /// `max_gap_us`: a step larger than this is reported as a gap (the sample is still usable).
  explicit TimestampMonitor(int64_t max_gap_us) : max_gap_us_(max_gap_us) {}
  /// Checks `utime` against the last accepted one; a rewind or duplicate is not accepted.
  Verdict check(int64_t utime);
  int64_t last() const { return last_; }
  int64_t rewinds() const { return rewinds_; }
  int64_t duplicates() const { return duplicates_; }
  int64_t gaps() const { return gaps_; }

 private:
  int64_t max_gap_us_;
  int64_t last_ = 0;
  bool have_last_ = false;
  int64_t rewinds_ = 0, duplicates_ = 0, gaps_ = 0;
};

const char* toString(TimestampMonitor::Verdict v);

}  // namespace gcslam
