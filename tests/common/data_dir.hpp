#pragma once
// Where the shared real data lives for tests: GCSLAM_DATA_DIR, else the build's default
// (../shared/data beside the checkout). Tests skip with a clear message when it is absent.
#include <cstdlib>
#include <filesystem>
#include <string>

namespace gcslam::testdata {

inline std::filesystem::path dataDir() {
  if (const char* env = std::getenv("GCSLAM_DATA_DIR"); env && *env) return env;
#ifdef GCSLAM_DATA_DIR_DEFAULT
  return GCSLAM_DATA_DIR_DEFAULT;
#else
  return "../shared/data";
#endif
}

inline std::filesystem::path kittiDrive0013() {
  return dataDir() / "kitti_raw_0013/raw_data/2011_09_26/2011_09_26_drive_0013_sync";
}

}  // namespace gcslam::testdata

#define GCSLAM_REQUIRE_DATA(path)                                                     \
  do {                                                                                \
    if (!std::filesystem::exists(path))                                               \
      GTEST_SKIP() << "real data not found at " << (path)                             \
                   << " (set GCSLAM_DATA_DIR to the shared data folder)";             \
  } while (0)
