#include "gcslam/graph/global_solve.hpp"

#include <chrono>
#include <future>

namespace gcslam::graph {

namespace {

class InlineGlobalSolver : public GlobalSolver {
 public:
  explicit InlineGlobalSolver(int apply_after_keyframes) : apply_after_(apply_after_keyframes) {}
  void start(std::unique_ptr<GlobalSolve> job) override {
    job->run();
    job_ = std::move(job);
  }
  std::unique_ptr<GlobalSolve> due(int keyframes) override {
    if (job_ && keyframes >= job_->startedAt() + apply_after_) return std::move(job_);
    return nullptr;
  }
  std::unique_ptr<GlobalSolve> wait() override { return std::move(job_); }

 private:
  int apply_after_;
  std::unique_ptr<GlobalSolve> job_;
};

class BackgroundGlobalSolver : public GlobalSolver {
 public:
  ~BackgroundGlobalSolver() override {
    if (done_.valid()) done_.wait();
  }
  void start(std::unique_ptr<GlobalSolve> job) override {
    job_ = std::move(job);
    done_ = std::async(std::launch::async, [j = job_.get()] { j->run(); });
  }
  std::unique_ptr<GlobalSolve> due(int /*keyframes*/) override {
    if (!job_ || done_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return nullptr;
    return wait();
  }
  std::unique_ptr<GlobalSolve> wait() override {
    if (!job_) return nullptr;
    done_.get();
    return std::move(job_);
  }

 private:
  std::unique_ptr<GlobalSolve> job_;
  std::future<void> done_;
};

}  // namespace

std::unique_ptr<GlobalSolver> makeGlobalSolver(Execution execution, int apply_after_keyframes) {
  if (execution == Execution::Background) return std::make_unique<BackgroundGlobalSolver>();
  return std::make_unique<InlineGlobalSolver>(apply_after_keyframes);
}

}  // namespace gcslam::graph
