#pragma once
// Time helpers. Our time is `int64_t utime`: microseconds since the Unix epoch (or a dataset's
// start), the time of validity of a measurement.
#include <cstdint>
#include <string>

#include <mrpt/core/Clock.h>

namespace gcslam {

constexpr int64_t kUsPerSecond = 1'000'000;

inline double utimeToSeconds(int64_t utime) { return static_cast<double>(utime) * 1e-6; }
int64_t secondsToUtime(double seconds);  ///< rounded to the nearest microsecond

/// mrpt::Clock counts 100 ns ticks since 1601-01-01; these convert to and from Unix utime.
int64_t toUtime(mrpt::Clock::time_point t);
mrpt::Clock::time_point fromUtime(int64_t utime);

/// Parses "YYYY-MM-DD HH:MM:SS[.fraction]" (UTC, as in KITTI's timestamps files) to utime.
/// Throws std::invalid_argument naming the text on malformed input.
int64_t parseDateTimeUtc(const std::string& text);

/// Wall-clock time now, as utime (for status reports and real-time playback only).
int64_t wallUtimeNow();

/// "1m23s", "4.2s": a duration for progress lines.
std::string formatDuration(double seconds);

}  // namespace gcslam
