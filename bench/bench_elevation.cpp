// The elevation self-calibration's own cost (issue 30: at most 5 % of the odometry's per-scan
// time), by stage, on a KITTI drive's scans: the ground of a scan (groundPoints: ring and
// azimuth cells, the walk up each bin, the voxel grid, the roughness test) and one pair's fit
// (solvePair) at the OXTS relative pose, as the odometry pairs keyframes (the newer one about
// pair_target_m from the older). The scans are preloaded and not de-skewed (the cost does not
// depend on it). Thread CPU time and wall time per call, median and max. Usage:
//   bench_elevation [KITTI_DRIVE] [--config FILE] [--set key=value]... [--repeat N]
// --config takes the odometry section's `elevation` (as gcslam run does).
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "data_dir.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/odometry/odometry.hpp"

using namespace gcslam;

namespace {

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double wallMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p / 100 * v.size()))];
}

struct Timed {
  std::vector<double> cpu, wall;
  void print(const char* what) const {
    std::printf("  %-34s %4zu calls: CPU median %6.2f ms, max %6.2f; wall median %6.2f ms, max %6.2f\n", what,
                cpu.size(), pct(cpu, 50), pct(cpu, 100), pct(wall, 50), pct(wall, 100));
  }
};

template <class Fn>
void timeIt(Timed* t, Fn&& fn) {
  const double c0 = threadCpuMs(), w0 = wallMs();
  fn();
  t->cpu.push_back(threadCpuMs() - c0);
  t->wall.push_back(wallMs() - w0);
}

}  // namespace

int run(int argc, char** argv) {
  std::string input = testdata::kittiDrive0013().string();
  config::Config cfg;
  std::vector<std::string> overrides;
  int repeat = 3;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--set") && i + 1 < argc) overrides.push_back(argv[++i]);
    else if (!std::strcmp(argv[i], "--config") && i + 1 < argc) cfg = config::Config::fromFile(argv[++i]);
    else if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc) {
      const double r = config::parseDouble(argv[++i], "--repeat");
      if (!(r >= 1 && r <= 1000 && r == std::floor(r)))
        throw std::invalid_argument(std::string("--repeat ") + argv[i] + ": a whole number from 1 to 1000");
      repeat = static_cast<int>(r);
    }
    else input = argv[i];
  }
  for (const auto& o : overrides) cfg.applyOverride(o);
  const auto params = odometry::Params::fromYaml(cfg.section("odometry")).elevation;
  io::KittiSource src(input, 0.0);
  std::vector<LidarScan> scans;
  while (auto e = src.next())
    if (auto* s = std::get_if<LidarScan>(&*e)) scans.push_back(std::move(*s));
  const auto gt = src.groundTruth();
  if (!gt || gt->size() != scans.size()) throw std::runtime_error(input + ": no OXTS pose for every scan");

  // The scans whose ground the odometry takes: one per pair_every_m of travel.
  std::vector<size_t> sampled;
  for (size_t i = 0; i < scans.size(); ++i)
    if (sampled.empty() || ((*gt)[i].T.translation() - (*gt)[sampled.back()].T.translation()).norm() >=
                               params.pair_every_m)
      sampled.push_back(i);
  Timed ground_t, pair_t;
  std::vector<std::vector<Eigen::Vector3f>> ground(sampled.size());
  size_t points = 0;
  for (int r = 0; r < repeat; ++r)
    for (size_t k = 0; k < sampled.size(); ++k) {
      const auto& s = scans[sampled[k]];
      timeIt(&ground_t, [&] { ground[k] = odometry::groundPoints(s.points, s.num_rings, params); });
      if (r == 0) points += ground[k].size();
    }
  const odometry::ElevationCalibrator cal(params);
  int pairs = 0;
  for (int r = 0; r < repeat; ++r)
    for (size_t k = 1; k < sampled.size(); ++k) {
      // The older partner nearest pair_target_m behind, within the bounds.
      const auto at = [&](size_t j) { return (*gt)[sampled[j]].T * scans[sampled[j]].T_body_lidar; };
      size_t best = k;
      double best_err = 1e9;
      for (size_t j = 0; j < k; ++j) {
        const double d = (at(j).translation() - at(k).translation()).norm();
        if (d >= params.pair_min_m && d <= params.pair_max_m && std::fabs(d - params.pair_target_m) < best_err)
          best = j, best_err = std::fabs(d - params.pair_target_m);
      }
      if (best == k) continue;
      timeIt(&pair_t, [&] { cal.solvePair(ground[best], ground[k], at(best).inverse() * at(k), 0.0); });
      pairs += r == 0;
    }
  std::printf("%s: %zu scans, ground taken from %zu (every %.1f m), %d pairs, %d repeats\n", src.describe().c_str(),
              scans.size(), sampled.size(), params.pair_every_m, pairs, repeat);
  std::printf("  ground points per scan: %.0f on average\n", double(points) / std::max<size_t>(1, sampled.size()));
  ground_t.print("ground of a scan (groundPoints)");
  pair_t.print("one pair's fit (solvePair)");
  const double per_drive = pct(ground_t.cpu, 50) * sampled.size() + pct(pair_t.cpu, 50) * pairs;
  std::printf("  per scan of the drive, CPU medians summed over its %zu grounds and %d pairs: %.2f ms\n",
              sampled.size(), pairs, per_drive / scans.size());
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_elevation: %s\n", e.what());
    return 1;
  }
}
