#pragma once
// Coming back to a saved map (`--map DIR`, `runtime.map`) as gcslam run and gcslam launch see
// it: the prior checked before any module starts, and status.json's "session" block from the
// modules' figures. The work itself is the modules': scancontext places the session in the map
// (GCSLAM_MAP_MATCH), the graph moves into its frame and anchors keyframes to it, the mapping
// serves its OctoMap.
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/types.hpp"

#include "gcslam/lcm/stack_config.hpp"

namespace gcslam::runtime {

class Recorder;

/// With `runtime.map` set: the modules it needs are in `modules` (scancontext, graph), the
/// folder is a finished run, and its config_used.yaml describes the same platform (the LiDAR,
/// its mount, the place descriptor). Throws std::runtime_error naming the file and the key that
/// differs. Nothing without a map.
void checkMapPrior(const lcm::StackConfig& sc, const std::vector<std::string>& modules);

/// Run folder `dir`'s config_used.yaml describes the platform `here` does (the LiDAR, its mount,
/// the place descriptor). Throws std::runtime_error beginning with `what` and the folder, naming
/// the key, its value in each and `here_name` (where `here` comes from).
void checkSamePlatform(const config::Config& here, const std::filesystem::path& dir, const std::string& what,
                       const std::string& here_name);

/// `--map-mode extend`, at the end of a run that read its whole input into `out_dir`: the map and
/// the session merged into out_dir/extended (gcslam merge), status.json's "session" given
/// "extended" (the folder and the merge's figures) or, when the session was never placed in the
/// map, "extend_error"; throws std::runtime_error then (the session's own outputs stay).
void extendMap(const lcm::RuntimeParams& runtime, const std::filesystem::path& out_dir);

/// status.json's "session": the map, the mode, whether and when the session was placed in it,
/// T_map_session, whether it is on the map (null without a map).
nlohmann::ordered_json sessionJson(const lcm::RuntimeParams& runtime, const Recorder& recorder);

/// The corrected poses (GCSLAM_POSE) with those the graph published before it placed the session
/// in the map re-expressed in the map's frame (T_map_session applied), so that pose.tum is in
/// one frame; unchanged without a map or a placement.
std::vector<StampedPose> posesInMapFrame(const lcm::RuntimeParams& runtime, const Recorder& recorder);

}  // namespace gcslam::runtime
