#include "gcslam/runtime/map_eval.hpp"

#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "gcslam/common/parallel.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "gcslam/mapping/map_accuracy.hpp"
#include "gcslam/mapping/point_map.hpp"
#include "gcslam/simulator/simulator.hpp"

namespace gcslam::runtime {
namespace fs = std::filesystem;

namespace {

nlohmann::ordered_json toJson(const mapping::DistanceSummary& d) {
  const auto finite = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr); };
  return {{"count", d.count},       {"median_m", finite(d.median_m)}, {"p95_m", finite(d.p95_m)},
          {"max_m", finite(d.max_m)}, {"mean_m", d.mean_m},             {"beyond_query_radius", d.beyond}};
}

}  // namespace

nlohmann::ordered_json evaluateMap(const std::string& world, const config::Section& simulator, const fs::path& map_dir) {
  const auto spec = sim::parseSimSpec(world);
  if (!spec)
    throw std::invalid_argument("--world '" + world + "': only simulated worlds (sim:<scenario>[?seed=N]) are known");
  const fs::path pcd = map_dir / "map.pcd", bt = map_dir / "map.bt";
  if (!fs::exists(pcd) && !fs::exists(bt))
    throw std::runtime_error(map_dir.string() + ": neither map.pcd nor map.bt (a run with the mapping module writes them)");
  sim::ScenarioParams p = sim::ScenarioParams::fromYaml(simulator, spec->scenario);
  spec->applyTo(p);  // as the run had it: the world of its world seed, its part of the route
  const fs::path traj = map_dir / "trajectory.tum";
  if (!fs::exists(traj))
    throw std::runtime_error(map_dir.string() + ": no trajectory.tum to place the map in the simulated world");
  const sim::Simulator s(p);
  const sim::World& w = s.world();
  // The map frame is the run's own: placed in the world by the SE(3) fit of the trajectory onto
  // the simulator's truth (the fit metrics.json's ATE uses). A bent map stays bent after it.
  eval::EvalOptions eo;
  eo.segments = {};
  const eval::Evaluation e = eval::evaluate(*s.groundTruth(), eval::readTrajectory(traj), eval::Pairing::ByTime, eo);
  const eval::Sim3 T_world_map = e.alignment;
  constexpr double kRadius = 5.0;  // [m] farther points count as "beyond"
  const mapping::SurfaceDistance distance = [&w, &T_world_map](const std::vector<Eigen::Vector3d>& in) {
    // Placed in the world in two halves, queried side by side (the point queries share nothing).
    const size_t half = in.size() / 2;
    std::vector<Eigen::Vector3d> a, b;
    a.reserve(half);
    b.reserve(in.size() - half);
    for (size_t i = 0; i < in.size(); ++i) (i < half ? a : b).push_back(T_world_map.apply(in[i]));
    std::vector<double> da, db;
    runSideBySide(2, [&] { da = w.distanceToSurface(a, kRadius); }, [&] { db = w.distanceToSurface(b, kRadius); });
    da.insert(da.end(), db.begin(), db.end());
    return da;
  };
  nlohmann::ordered_json j;
  j["world"] = world;
  j["seed"] = p.seed;
  j["query_radius_m"] = kRadius;
  j["alignment"]["method"] = "se3 fit of trajectory.tum onto the truth";
  j["alignment"]["ate_rmse_m"] = e.ate.stats.rmse;
  j["alignment"]["translation_m"] = std::vector<double>{T_world_map.t.x(), T_world_map.t.y(), T_world_map.t.z()};
  j["alignment"]["rotation_deg"] = Eigen::AngleAxisd(T_world_map.R).angle() * 180 / M_PI;
  if (fs::exists(pcd)) {
    const auto cloud = mapping::readCloud(pcd);
    j["point_map"] = {{"file", pcd.filename().string()}, {"distance", toJson(mapping::cloudAccuracy(cloud, distance).distance)}};
  }
  if (fs::exists(bt)) {
    octomap::OcTree tree(0.1);
    if (!tree.readBinary(bt.string())) throw std::runtime_error(bt.string() + ": OctoMap cannot read it as a binary tree");
    const auto o = mapping::octomapAccuracy(tree, distance);
    j["octomap"] = {{"file", bt.filename().string()},
                    {"resolution_m", o.resolution_m},
                    {"occupied_voxels", o.occupied},
                    {"within_one_voxel", o.within_one_voxel},
                    {"distance", toJson(o.distance)}};
  }
  return j;
}

std::string mapAccuracyTable(const nlohmann::ordered_json& j) {
  std::string out = "map accuracy against " + j["world"].get<std::string>() + " (seed " +
                    std::to_string(j["seed"].get<uint32_t>()) + ")\n";
  char b[256];
  const auto v = [](const nlohmann::ordered_json& x) { return x.is_null() ? INFINITY : x.get<double>(); };
  if (j.contains("point_map")) {
    const auto& d = j["point_map"]["distance"];
    std::snprintf(b, sizeof b, "  map.pcd: %zu points, distance to the true surface median %.3f m, p95 %.3f m, max %.3f m\n",
                  d["count"].get<size_t>(), v(d["median_m"]), v(d["p95_m"]), v(d["max_m"]));
    out += b;
  }
  if (j.contains("octomap")) {
    const auto& o = j["octomap"];
    std::snprintf(b, sizeof b, "  map.bt: %zu occupied voxels of %.2f m, %.1f %% within one voxel of a true surface\n",
                  o["occupied_voxels"].get<size_t>(), o["resolution_m"].get<double>(),
                  100 * o["within_one_voxel"].get<double>());
    out += b;
  }
  return out;
}

}  // namespace gcslam::runtime
