#pragma once
// `gcslam eval-map` and the map part of a simulated run's metrics.json: a finished run's
// map.pcd and map.bt against the simulator's true world.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "gcslam/common/config.hpp"

namespace gcslam::runtime {

/// `world`: "sim:<scenario>[?seed=N]", built with the `simulator` section (the run's own config,
/// so the world is the one it drove through). Reads map_dir/map.pcd and map_dir/map.bt (either
/// may be absent, not both). Throws naming what is missing or malformed.
nlohmann::ordered_json evaluateMap(const std::string& world, const config::Section& simulator,
                                   const std::filesystem::path& map_dir);

/// A few lines for people: median / p95 / max and the OctoMap's share near a surface.
std::string mapAccuracyTable(const nlohmann::ordered_json& j);

}  // namespace gcslam::runtime
