#pragma once
// Two pieces of work side by side, the one way the tree splits work over its two cores: `here`
// on the calling thread and `there` on a second one when `threads` >= 2, else one after the
// other. Callers split their data so that the joined result does not depend on `threads`.
// (std::thread per call measured against TBB's parallel_invoke: docs/DECISIONS.md 31.)
#include <thread>
#include <utility>

namespace gcslam {

/// Where a module's slow, self-contained work runs (the graph's global solve, the OctoMap's
/// rebuilds). The cores are synchronous and hand such work to one wrapper each: Inline runs it in
/// the caller's thread at fixed points of the input, so the outputs do not depend on timing
/// (gcslam run); Background runs it on a worker thread and takes the result when it is ready
/// (a live process).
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

}  // namespace gcslam
