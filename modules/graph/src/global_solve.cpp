#include "gcslam/graph/global_solve.hpp"

namespace gcslam::graph {

void GlobalSolver::start(std::unique_ptr<GlobalSolve> job) {
  wait();
  job_ = std::move(job);
  worker_.start([j = job_.get()] { j->run(); });
}

std::unique_ptr<GlobalSolve> GlobalSolver::due(int keyframes) {
  if (!job_) return nullptr;
  const bool ready = worker_.execution() == Execution::Inline ? keyframes >= job_->startedAt() + apply_after_
                                                              : worker_.done();
  return ready ? wait() : nullptr;
}

std::unique_ptr<GlobalSolve> GlobalSolver::wait() {
  worker_.wait();
  return std::move(job_);
}

}  // namespace gcslam::graph
