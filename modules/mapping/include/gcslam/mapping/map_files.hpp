#pragma once
// The mapping module's files: a finished map written into a run folder (the node calls
// writeMapFiles at the end of input), keyframes/poses.csv read back, the pictures, and
// `gcslam map`'s re-export of a finished run.
#include <filesystem>
#include <map>
#include <vector>

#include "gcslam/mapping/mapper.hpp"

namespace gcslam::mapping {

/// What writeMapFiles wrote.
struct WrittenMap {
  std::vector<std::filesystem::path> files;
  size_t octomap_leaves = 0;
};

/// DIR/keyframes/poses.csv (beside the store's clouds), DIR/map.pcd (unless the point map is
/// empty: a warning), DIR/map.bt, octomap_rebuilds.csv, mapping_timing.csv and, with
/// `plots`, DIR/plots/map_top.png and map_side.png (a failed plot is a warning). Each atomically.
WrittenMap writeMapFiles(const std::filesystem::path& dir, const FinishedMap& map, const Mapper& mapper);

/// keyframes/poses.csv: id, utime and T_map_body of every keyframe at full precision.
void writePoses(const std::filesystem::path& path, const PoseMap& poses, const std::map<int64_t, int64_t>& utimes);
/// Reads it back (with `utimes`, each keyframe's time too); errors name the file and the line.
PoseMap readPoses(const std::filesystem::path& path, std::map<int64_t, int64_t>* utimes = nullptr);

/// plots/map_top.png (height-coloured top view with the trajectory) and map_side.png (x against
/// height, where a bent map shows), from at most `max_points` of the map.
std::vector<std::filesystem::path> writeMapPlots(const std::vector<Point>& map, const PoseMap& trajectory,
                                                 const std::filesystem::path& dir, size_t max_points = 150000);

/// `gcslam map`: a finished run's map (its keyframes/ store and poses.csv) at another resolution
/// or format, without running the stack. `format` by the output's extension: .pcd, .ply, .bt.
struct ReexportReport {
  size_t keyframes = 0, points = 0, leaves = 0;
  double ms = 0;
};
ReexportReport reexport(const std::filesystem::path& run_dir, const std::filesystem::path& out, Params p);

}  // namespace gcslam::mapping
