#pragma once
// Keyframes in id order across a module's restart. A resumed module says from when it resumed
// (resume_utime on GCSLAM_STATUS) and the odometry publishes again the keyframes it missed; but
// a new keyframe may reach it before them (it was queued while the module restored its state).
// For a few seconds after a resume, a keyframe beyond a gap is held until the gap is filled, then
// handed over in id order; a keyframe already handled is a repeat, counted and ignored. When the
// wait runs out the held keyframes go on, the gap is reported. Not used without a resume.
#include <chrono>
#include <cstdint>
#include <map>
#include <vector>

namespace gcslam::lcm {

template <class Keyframe>
class CatchUp {
 public:
  explicit CatchUp(double wait_s = 3.0) : wait_(std::chrono::duration<double>(wait_s)) {}

  /// After a resume whose newest keyframe is `last_id` (-1: none).
  void open(int64_t last_id) {
    last_id_ = last_id;
    deadline_ = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(wait_);
    open_ = true;
  }
  void handled(int64_t id) { last_id_ = std::max(last_id_, id); }

  /// What to handle now, in id order: nothing (a repeat, or held), `k`, or `k` and the held ones
  /// it let through.
  std::vector<Keyframe> offer(Keyframe k) {
    std::vector<Keyframe> out;
    if (k.id <= last_id_ || held_.count(k.id)) {
      ++repeated_;
      return out;
    }
    held_.emplace(k.id, std::move(k));
    release(out, open_ && std::chrono::steady_clock::now() < deadline_);
    return out;
  }
  /// The held keyframes, once the wait has run out (call on any message).
  std::vector<Keyframe> expire() {
    std::vector<Keyframe> out;
    if (!held_.empty() && std::chrono::steady_clock::now() >= deadline_) release(out, false);
    return out;
  }
  int64_t repeated() const { return repeated_; }
  int64_t gaps() const { return gaps_; }  ///< keyframe ids skipped when the wait ran out

 private:
  /// Hands over the held keyframes from last_id_ + 1 on; with `wait`, stops at a gap.
  void release(std::vector<Keyframe>& out, bool wait) {
    while (!held_.empty()) {
      auto it = held_.begin();
      if (wait && it->first != last_id_ + 1) return;
      if (it->first != last_id_ + 1 && last_id_ >= 0) gaps_ += it->first - last_id_ - 1;
      last_id_ = it->first;
      out.push_back(std::move(it->second));
      held_.erase(it);
    }
    open_ = open_ && wait;
  }

  std::chrono::duration<double> wait_;
  std::chrono::steady_clock::time_point deadline_{};
  bool open_ = false;
  int64_t last_id_ = -1, repeated_ = 0, gaps_ = 0;
  std::map<int64_t, Keyframe> held_;
};

}  // namespace gcslam::lcm
