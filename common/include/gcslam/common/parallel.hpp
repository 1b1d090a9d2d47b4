#pragma once
// The two ways the tree puts work on its second core:
// - runSideBySide: `here` on the calling thread and `there` on a second one when `threads` >= 2,
//   else one after the other. Callers split their data so that the joined result does not depend
//   on `threads`. (std::thread per call measured against TBB's parallel_invoke: decision 32.)
// - Worker: one piece of slow, self-contained work at a time (the graph's global solve, an
//   OctoMap rebuild's casting), in the caller's thread or on a thread of its own, as the module's
//   `Execution` says. The cores stay synchronous; their asynchrony is this (decision 76).
#include <atomic>
#include <exception>
#include <functional>
#include <thread>
#include <utility>

namespace gcslam {

/// Where a module's slow work runs. Inline: in the caller's thread at fixed points of the input,
/// so the outputs do not depend on timing (gcslam run). Background: on a worker thread, the
/// result taken when it is ready (a live process).
enum class Execution { Inline, Background };

template <class Here, class There>
void runSideBySide(int threads, Here&& here, There&& there) {
  if (threads < 2) {
    here();
    there();
    return;
  }
  std::thread worker(std::forward<There>(there));
  here();
  worker.join();
}

/// Runs one piece of work at a time: Inline within start(), Background on a thread of its own.
/// Whatever the work touches is the caller's to keep alive and unchanged until done(). An
/// exception the work throws reaches the caller from wait() (Inline: from start()).
class Worker {
 public:
  explicit Worker(Execution execution) : execution_(execution) {}
  ~Worker() { join(); }
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  /// Starts `work` (after the previous one, if any, has finished).
  void start(std::function<void()> work) {
    wait();
    if (execution_ == Execution::Inline) {
      work();
      return;
    }
    done_ = false;
    thread_ = std::thread([this, work = std::move(work)] {
      try {
        work();
      } catch (...) {
        error_ = std::current_exception();
      }
      done_ = true;
    });
  }
  /// The work started last has finished (true when there is none).
  bool done() const { return done_; }
  /// Until it has; rethrows what it threw.
  void wait() {
    join();
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }
  Execution execution() const { return execution_; }

 private:
  void join() {
    if (thread_.joinable()) thread_.join();
  }

  Execution execution_;
  std::thread thread_;
  std::atomic<bool> done_{true};
  std::exception_ptr error_;  ///< written by the thread before done_, read after join()
};

}  // namespace gcslam
