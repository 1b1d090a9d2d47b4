#pragma once
// Minimal leveled logging to stderr, one line per call, safe from several threads.
#include <chrono>
#include <cstdint>
#include <sstream>
#include <string>

namespace gcslam::log {

enum class Level { Debug = 0, Info = 1, Warn = 2, Error = 3 };

void setLevel(Level level);
Level level();
/// Parses "debug", "info", "warn", "error"; throws std::invalid_argument otherwise.
Level parseLevel(const std::string& text);

void write(Level level, const std::string& module, const std::string& text);

/// MRPT's exceptions carry call stacks over many lines: their "Message:" lines only, joined
/// (the text unchanged if it has none).
std::string conciseMrptError(const std::string& what);

/// Lets through at most one message per period; counts the ones it held back.
class Throttle {
 public:
  explicit Throttle(double period_s = 5.0) : period_(period_s) {}
  /// True if a message may be written now. `suppressed` receives how many were held back.
  bool ready(int64_t* suppressed = nullptr);

 private:
  double period_;
  std::chrono::steady_clock::time_point last_{};
  bool first_ = true;
  int64_t held_ = 0;
};

}  // namespace gcslam::log

#define GCSLAM_LOG_(lvl, module, expr)                                   \
  do {                                                                  \
    if (static_cast<int>(lvl) >= static_cast<int>(::gcslam::log::level())) { \
      std::ostringstream gcslam_log_os_;                                \
      gcslam_log_os_ << expr;                                           \
      ::gcslam::log::write(lvl, module, gcslam_log_os_.str());          \
    }                                                                   \
  } while (0)

#define GCSLAM_DEBUG(module, expr) GCSLAM_LOG_(::gcslam::log::Level::Debug, module, expr)
#define GCSLAM_INFO(module, expr) GCSLAM_LOG_(::gcslam::log::Level::Info, module, expr)
#define GCSLAM_WARN(module, expr) GCSLAM_LOG_(::gcslam::log::Level::Warn, module, expr)
#define GCSLAM_ERROR(module, expr) GCSLAM_LOG_(::gcslam::log::Level::Error, module, expr)
