#pragma once
// Input validation shared by every node and importer: bad sensor data is reported and dropped,
// never allowed to crash a module or poison an estimate.
#include <cstdint>
#include <string>

#include "gcslam/common/types.hpp"

namespace gcslam {

/// Where an input file is damaged (truncated, corrupt) and what is wrong there. What was read
/// before it is kept; a run that met damage ends "partial" (exit code kExitPartial).
struct InputDamage {
  std::string file;
  std::string location;  ///< "byte 1234", "record 665 at byte 8123", ...
  std::string problem;
  std::string describe() const { return file + ", " + location + ": " + problem; }
};

/// Exit code of a command whose input was damaged but whose outputs were written from the good
/// part (1 is a failure with nothing usable, 0 success).
constexpr int kExitPartial = 3;

/// Empty if `utime` can be a sensor's time, else why not: 0 or negative (never set), or more
/// than a day ahead of this computer's clock (a corrupt or mis-set stamp).
std::string checkUtime(int64_t utime);

/// Empty if `R` is a rotation within `tolerance` (finite, orthonormal, determinant +1), else
/// what it is instead.
std::string checkRotation(const Eigen::Matrix3d& R, double tolerance);

/// Removes points with a non-finite coordinate, intensity or time. Returns how many it removed.
size_t removeNonFinitePoints(LidarScan& scan);

/// Empty string if the sample is usable, else what is wrong with it.
std::string checkImu(const ImuSample& s);
std::string checkGps(const GpsFix& f);
std::string checkWheel(const WheelOdom& w);
/// Checks the header of a scan (time, duration, extrinsic); points are checked separately.
std::string checkScanHeader(const LidarScan& s);
/// The check of any sensor event, as every input applies it: empty if usable, else why not. A
/// scan's non-finite points are removed (how many: `removed_points`), and a scan left without
/// any is refused. The time is checked separately (checkUtime, TimestampMonitor).
std::string checkEvent(SensorEvent& e, int64_t* removed_points);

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
