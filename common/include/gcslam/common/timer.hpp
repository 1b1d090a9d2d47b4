#pragma once
// Timing of an algorithm's stages without stopwatch lines between its steps: a ScopedTimer
// adds the wall time of its scope to a counter when the scope ends.
//
//   { ScopedTimer t(&result.features_ms); f = extractFeatures(...); }
#include <chrono>

namespace gcslam {

class ScopedTimer {
 public:
  /// `total_ms` [ms] receives the elapsed time when the timer goes out of scope.
  explicit ScopedTimer(double* total_ms) : total_ms_(total_ms), start_(Clock::now()) {}
  ~ScopedTimer() { *total_ms_ += elapsedMs(); }
  ScopedTimer(const ScopedTimer&) = delete;
  ScopedTimer& operator=(const ScopedTimer&) = delete;
  /// [ms] since construction.
  double elapsedMs() const {
    return std::chrono::duration<double, std::milli>(Clock::now() - start_).count();
  }

 private:
  using Clock = std::chrono::steady_clock;
  double* total_ms_;
  Clock::time_point start_;
};

}  // namespace gcslam
