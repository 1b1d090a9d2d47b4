// bench_mapping: the OctoMap and the point-cloud map on a finished run's keyframes.
//   bench_mapping --run DIR [--config C] [--set key=value]...
// Casts every keyframe of DIR/keyframes at its final pose (DIR/keyframes/poses.csv) in id order,
// as the mapping node does, and prints the insertion time per keyframe (median, p90, max), how
// far behind real time a single mapping thread falls (keyframes arrive at their own times), the
// OctoMap's size and memory, and the time of the point map at the end. Mapping parameters come
// from DIR/config_used.yaml unless --config is given; --set overrides them.
// --loop-deg D: a loop closure's rebuild instead. Every keyframe is cast at its final pose turned
// about the first keyframe by a yaw growing along the route to D degrees at its end (odometry's
// drift), then the final poses arrive at once, as after a loop, and the one rebuild they start is
// timed, with this process's peak resident memory over the rebuild alone.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <string>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/common/timer.hpp"
#include "gcslam/eval/resources.hpp"
#include "gcslam/mapping/map_files.hpp"
#include "gcslam/mapping/mapper.hpp"

using namespace gcslam;
using namespace gcslam::mapping;
namespace fs = std::filesystem;

namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

/// Resets this process's peak resident memory (VmHWM) to its current one (proc(5), clear_refs 5).
bool resetPeakRss() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
  return static_cast<bool>(f.flush());
}

/// The loop-closure case (--loop-deg): cast at drifted poses, then the final ones at once.
void loopRebuild(const Params& p, const KeyframeStore& store, const PoseMap& poses, double loop_deg) {
  OccupancyMap map(p.occupancy, store);
  const Eigen::Isometry3d first = poses.begin()->second;
  const double n = static_cast<double>(poses.size());
  size_t k = 0;
  for (const auto& [id, T] : poses) {
    const double yaw = loop_deg * M_PI / 180 * (k++ / n);
    Eigen::Isometry3d drift = Eigen::Isometry3d::Identity();
    drift.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    map.insert(id, first * drift * first.inverse() * T);
  }
  const auto before = eval::sampleProcess(0);
  const bool reset = resetPeakRss();
  const auto base = eval::sampleProcess(0);
  map.updatePoses(poses);
  const auto after = eval::sampleProcess(0);
  if (map.rebuilds().empty()) throw std::runtime_error("the drifted poses started no rebuild");
  const RebuildReport& r = map.rebuilds().back();
  std::printf("loop of %.2f deg: rebuilt %zu blocks, %zu keyframes cast again (%zu moved) in %.2f s\n", loop_deg,
              r.blocks, r.keyframes, r.moved, r.ms / 1000);
  std::printf(
      "resident memory: %.0f MiB before the rebuild (peak so far %.0f MiB), %.0f MiB after; peak during it %s\n",
      base->rss_mib, before->peak_rss_mib, after->rss_mib,
      reset ? (std::to_string(static_cast<int>(after->peak_rss_mib + 0.5)) + " MiB").c_str()
            : "unknown (/proc/self/clear_refs not writable)");
  std::printf("octomap: %zu leaves, %.1f MiB\n", map.tree().getNumLeafNodes(), map.tree().memoryUsage() / 1048576.0);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"OctoMap insertion and point-map time on a finished run's keyframes"};
  std::string run, config_path;
  std::vector<std::string> sets;
  int limit = 0;
  bool point_map = true;
  app.add_option("--run", run, "a gcslam run folder with keyframes/ (the mapping module ran)")->required();
  app.add_option("--config", config_path, "mapping parameters from this config (default: the run's)");
  app.add_option("--set", sets, "override, e.g. mapping.octomap.max_range_m=20 (repeatable)");
  app.add_option("--keyframes", limit, "only the first N keyframes (0: all)");
  app.add_flag("!--no-point-map", point_map, "skip the point map");
  double loop_deg = 0;
  app.add_option("--loop-deg", loop_deg, "time one loop closure's rebuild instead: the route drifted by this yaw [deg]")
      ->check(CLI::Range(0.01, 90.0));
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    config::Config c = config::Config::fromFile(config_path.empty() ? fs::path(run) / "config_used.yaml" : fs::path(config_path));
    for (const auto& s : sets) c.applyOverride(s);
    Params p = Params::fromYaml(c.section("mapping"));
    const auto store = KeyframeStore::open(fs::path(run) / "keyframes");
    PoseMap poses = readPoses(fs::path(run) / "keyframes" / "poses.csv");
    if (limit > 0 && static_cast<size_t>(limit) < poses.size()) poses.erase(std::next(poses.begin(), limit), poses.end());
    if (poses.empty()) throw std::runtime_error(run + "/keyframes/poses.csv: no keyframes");
    if (loop_deg > 0) {
      loopRebuild(p, *store, poses, loop_deg);
      return 0;
    }
    OccupancyMap map(p.occupancy, *store);
    std::vector<double> ms;
    std::vector<int64_t> utimes;
    size_t points = 0;
    for (const auto& [id, T] : poses) {
      const auto kf = store->get(id);  // read before timing: the node has the cloud in memory
      points += kf->points.size();
      utimes.push_back(kf->utime);
      ms.push_back(map.insert(id, T));
    }
    // One mapping thread, keyframes arriving at their times: how many wait at worst.
    double free_at = 0;
    size_t worst_behind = 0;
    std::vector<double> finish(ms.size());
    for (size_t k = 0; k < ms.size(); ++k) {
      const double arrive = (utimes[k] - utimes[0]) * 1e-6;
      free_at = std::max(free_at, arrive) + ms[k] * 1e-3;
      finish[k] = free_at;
      size_t behind = 0;  // keyframes arrived before this one finished, not yet done
      for (size_t j = k + 1; j < ms.size() && (utimes[j] - utimes[0]) * 1e-6 < finish[k]; ++j) ++behind;
      worst_behind = std::max(worst_behind, behind);
    }
    const double span_s = (utimes.back() - utimes.front()) * 1e-6;
    std::printf("run %s: %zu keyframes over %.1f s, %.0f points each on average\n", run.c_str(), ms.size(), span_s,
                static_cast<double>(points) / ms.size());
    std::printf("octomap %.2f m, returns to %.0f m, free space to %.0f m: insert median %.1f ms, p90 %.1f ms, max %.1f ms, total %.1f s\n",
                p.occupancy.resolution_m, p.occupancy.max_range_m, p.occupancy.free_range_m, percentile(ms, 0.5), percentile(ms, 0.9),
                *std::max_element(ms.begin(), ms.end()), std::accumulate(ms.begin(), ms.end(), 0.0) / 1000);
    std::printf("real time, one mapping thread: at worst %zu keyframe(s) waiting; done %.1f s after the last arrived\n",
                worst_behind, std::max(0.0, free_at - span_s));
    std::printf("octomap: %zu leaves, %.1f MiB\n", map.tree().getNumLeafNodes(), map.tree().memoryUsage() / 1048576.0);
    if (point_map) {
      PointMapStats st;
      const auto cloud = buildPointMap(*store, poses, p.cloud, &st);
      std::printf("point map %.2f m: %zu of %zu points in %zu tiles, %.1f s\n", p.cloud.voxel_m, st.points,
                  st.input_points, st.tiles, st.ms / 1000);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_mapping: %s\n", e.what());
    return 1;
  }
  return 0;
}
