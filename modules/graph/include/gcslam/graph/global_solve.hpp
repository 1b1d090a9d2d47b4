#pragma once
// The graph's global tier as a job: PoseGraph snapshots its estimate and active factors into a
// GlobalSolve, whose run() touches nothing else, and applies the result later. Where the job runs
// and when its result is taken is the GlobalSolver's (the pattern of GLIM's asynchronous
// wrappers): the graph itself never starts a thread.
#include <memory>

#include "gcslam/common/parallel.hpp"

namespace gcslam::graph {

class GlobalSolve {
 public:
  explicit GlobalSolve(int started_at) : started_at_(started_at) {}
  virtual ~GlobalSolve() = default;
  /// Solves the snapshot (on any thread: it reads only its own copy and the graph's immutable
  /// cost functions).
  virtual void run() = 0;
  int startedAt() const { return started_at_; }  ///< keyframes in the graph when it started

 private:
  int started_at_;
};

/// One global solve at a time. Inline (gcslam run): solved in start() and due exactly
/// `apply_after_keyframes` keyframes after it started, so the outputs do not depend on timing.
/// Background (live): solved on a worker thread and due at the first update after it finished.
class GlobalSolver {
 public:
  GlobalSolver(Execution execution, int apply_after_keyframes)
      : apply_after_(apply_after_keyframes), worker_(execution) {}
  void start(std::unique_ptr<GlobalSolve> job);
  /// The job to apply in an update that brings the graph to `keyframes`, if its result is due.
  std::unique_ptr<GlobalSolve> due(int keyframes);
  /// The job started, finished (end of input); null if none.
  std::unique_ptr<GlobalSolve> wait();

 private:
  int apply_after_;
  std::unique_ptr<GlobalSolve> job_;
  Worker worker_;  ///< after job_: destroyed first, it ends a running solve before the job goes
};

}  // namespace gcslam::graph
