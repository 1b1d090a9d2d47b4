// The trajectory readers of `gcslam eval` (eval/evaluation.hpp): format detection, then TUM or
// KITTI, on any text.
#include <stdexcept>

#include "fuzz_input.hpp"
#include "gcslam/eval/evaluation.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto p = gcslam::fuzz::writeScratch(data, size, ".txt");
  try {
    gcslam::eval::TrajectoryFormat fmt;
    (void)gcslam::eval::readTrajectory(p, &fmt);
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
