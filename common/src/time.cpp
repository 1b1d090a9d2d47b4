#include "gcslam/common/time.hpp"

#include <chrono>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <stdexcept>

namespace gcslam {
namespace {
// Ticks of 100 ns between 1601-01-01 (Windows FILETIME epoch used by mrpt::Clock) and 1970-01-01.
constexpr int64_t kFiletimeToUnixTicks = 116444736000000000LL;
}  // namespace

int64_t secondsToUtime(double seconds) { return static_cast<int64_t>(std::llround(seconds * 1e6)); }

int64_t toUtime(mrpt::Clock::time_point t) {
  const int64_t ticks = t.time_since_epoch().count();
  // A corrupt stamp near the bottom of the range saturates (the validation refuses it) instead
  // of overflowing.
  if (ticks < INT64_MIN + kFiletimeToUnixTicks) return INT64_MIN / 10;
  const int64_t unix_ticks = ticks - kFiletimeToUnixTicks;
  // Floor division so that negative times round consistently.
  int64_t q = unix_ticks / 10, r = unix_ticks % 10;
  if (r < 0) --q;
  return q;
}

mrpt::Clock::time_point fromUtime(int64_t utime) {
  return mrpt::Clock::time_point(mrpt::Clock::duration(utime * 10 + kFiletimeToUnixTicks));
}

int64_t parseDateTimeUtc(const std::string& text) {
  int Y, M, D, h, m;
  char sec_buf[40] = {0};
  int consumed = 0;
  if (std::sscanf(text.c_str(), "%4d-%2d-%2d %2d:%2d:%39s%n", &Y, &M, &D, &h, &m, sec_buf,
                  &consumed) != 6)
    throw std::invalid_argument("malformed date-time '" + text +
                                "' (expected YYYY-MM-DD HH:MM:SS.fraction)");
  // Seconds with up to nanosecond fraction: split at the dot to keep full precision.
  const std::string s(sec_buf);
  const auto dot = s.find('.');
  const std::string whole = s.substr(0, dot);
  std::string frac = dot == std::string::npos ? "" : s.substr(dot + 1);
  for (char c : whole + frac)
    if (c < '0' || c > '9') throw std::invalid_argument("malformed seconds in '" + text + "'");
  if (whole.empty() || M < 1 || M > 12 || D < 1 || D > 31 || h > 23 || m > 59 ||
      std::stoi(whole) > 60)
    throw std::invalid_argument("date-time out of range: '" + text + "'");
  std::tm tm{};
  tm.tm_year = Y - 1900;
  tm.tm_mon = M - 1;
  tm.tm_mday = D;
  tm.tm_hour = h;
  tm.tm_min = m;
  tm.tm_sec = std::stoi(whole);
  const int64_t epoch_s = static_cast<int64_t>(timegm(&tm));
  // Round the fraction to microseconds.
  frac.resize(9, '0');
  const int64_t ns = std::stoll(frac);
  return epoch_s * kUsPerSecond + (ns + 500) / 1000;
}

int64_t wallUtimeNow() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string formatDuration(double seconds) {
  char buf[64];
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  if (seconds < 60) {
    std::snprintf(buf, sizeof buf, "%.1fs", seconds);
  } else if (seconds < 3600) {
    std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(seconds / 60),
                  static_cast<int>(seconds) % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(seconds / 3600),
                  (static_cast<int>(seconds) / 60) % 60);
  }
  return buf;
}

}  // namespace gcslam
