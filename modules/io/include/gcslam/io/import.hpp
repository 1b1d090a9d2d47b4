#pragma once
// Dataset import into our rawlog layout, with the reference trajectory beside it.
#include <filesystem>
#include <functional>
#include <string>

#include "gcslam/io/event_source.hpp"

namespace gcslam::io {

struct ImportSummary {
  int64_t scans = 0, imu = 0, gps = 0, wheel = 0;
  int64_t points = 0;
  std::filesystem::path rawlog, reference;  ///< reference is empty if none was written
  /// Where the input was damaged (empty: intact); the rawlog holds what came before.
  std::vector<InputDamage> damage;
};

/// Progress callback: (scans written, fraction of input in [0, 1] or < 0 if unknown).
using ProgressFn = std::function<void(int64_t, double)>;

/// Streams every event of `src` into `out` (atomically: temp file, then rename). Damage that
/// ends the source (DamagedInput) ends the rawlog there, recorded in the summary.
ImportSummary writeRawlog(EventSource& src, const std::filesystem::path& out,
                          const ProgressFn& progress = {});

/// `OUT.rawlog` -> `OUT.gt.tum` (the reference trajectory's name beside a rawlog).
std::filesystem::path referencePathFor(const std::filesystem::path& rawlog);

}  // namespace gcslam::io
