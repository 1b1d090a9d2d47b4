#pragma once
// Two pieces of work side by side, the one way the tree splits work over its two cores: `here`
// on the calling thread and `there` on a second one when `threads` >= 2, else one after the
// other. Callers split their data so that the joined result does not depend on `threads`.
// (std::thread per call measured against TBB's parallel_invoke: docs/DECISIONS.md 31.)
#include <thread>
#include <utility>

namespace gcslam {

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
