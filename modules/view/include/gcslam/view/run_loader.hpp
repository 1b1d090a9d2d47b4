#pragma once
// A finished run's folder (gcslam run --out, gcslam launch's logs/<run>/) into the scene: the
// keyframe store at its final poses (keyframes/, poses.csv), or map.pcd when there is no store;
// the optimised path; odometry.tum and pose.tum; accepted loops (loop_attempts.csv); GPS fixes
// (gps.csv); each module's final status (status.json). Every file is optional except that the
// folder must hold a trajectory or a map; a damaged file is an error naming it. A session of
// `--map DIR` also shows DIR's keyframes, and a merged folder its earlier sessions, as layer 1.
#include <filesystem>
#include <functional>
#include <string>

#include "gcslam/view/assembler.hpp"

namespace gcslam::view {

struct RunSummary {
  size_t keyframes = 0, map_points = 0, odometry = 0, poses = 0, loops = 0, gps = 0, modules = 0;
  int64_t first_utime = 0, last_utime = 0;  ///< [us] the data's time span
  std::vector<std::string> files;           ///< what was read
  std::string prior_map;                    ///< a session of --map DIR: DIR, when its keyframes were shown
  size_t prior_keyframes = 0;
  size_t sessions = 1;                      ///< a merged folder (gcslam merge): the sessions it holds
};

/// Chunk ids of a saved map's keyframes: kPriorChunkIds - id, never a keyframe id of this run
/// (nor a map.pcd piece's, -1 - piece), so the run's path never moves them.
constexpr int64_t kPriorChunkIds = -(int64_t{1} << 40);

/// The keyframes of a saved map (`--map DIR`'s folder) at their final poses, as layer-1 chunks.
/// Returns how many; throws naming the folder when it has no keyframe store.
size_t loadPriorMap(const std::filesystem::path& map_dir, Scene& scene);

/// `progress(done, total)` is called while keyframes load.
RunSummary loadRun(const std::filesystem::path& dir, Assembler& assembler, Scene& scene,
                   const std::function<void(size_t, size_t)>& progress = {});

/// The page's description of a loaded run: complete, its time span, and how many chunks and
/// keyframes a page has to receive before it has everything.
nlohmann::json runInfo(const std::filesystem::path& dir, const RunSummary& r, const Scene& scene);

/// GCSLAM_STATUS-like entries from a status.json's "modules" section.
std::vector<ModuleStatus> statusesFromJson(const nlohmann::json& status_json);

}  // namespace gcslam::view
