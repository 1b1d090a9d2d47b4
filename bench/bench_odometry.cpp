// Odometry speed and accuracy: the core alone over a preloaded input (so that decoding never
// competes with it for the second core), per-stage medians, p99, and the errors against the
// input's ground truth. Usage:
//   bench_odometry [KITTI_DRIVE | sim:SCENARIO[?duration=S]] [--config FILE] [--set key=value]...
//                  [--tum FILE] [--vertical-correction-deg D]
// --config takes the odometry section of a config file (as gcslam run does);
// --tum writes the estimate to FILE and the ground truth to FILE.gt (TUM format);
// --vertical-correction-deg replaces KITTI's default 0.205 deg correction.
// On KITTI it also prints the errors against the OXTS velocity track (io/kitti.hpp) and that
// track's own ATE against the OXTS positions: how far the reference agrees with itself.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include "data_dir.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "gcslam/eval/resources.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/odometry/odometry.hpp"
#include "gcslam/simulator/simulator.hpp"

using namespace gcslam;

namespace {

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p / 100 * v.size()))];
}

double sum(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0); }

struct Args {
  std::string input = testdata::kittiDrive0013().string();
  config::Config cfg;
  std::string tum_out;
  double vertical_correction_deg = io::kKittiVerticalCorrectionDeg;
};

Args parseArgs(int argc, char** argv) {
  Args a;
  std::vector<std::string> overrides;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--set") && i + 1 < argc) overrides.push_back(argv[++i]);
    else if (!std::strcmp(argv[i], "--config") && i + 1 < argc) a.cfg = config::Config::fromFile(argv[++i]);
    else if (!std::strcmp(argv[i], "--tum") && i + 1 < argc) a.tum_out = argv[++i];
    else if (!std::strcmp(argv[i], "--vertical-correction-deg") && i + 1 < argc)
      a.vertical_correction_deg = config::parseDouble(argv[++i], "--vertical-correction-deg");
    else a.input = argv[i];
  }
  for (const auto& o : overrides) a.cfg.applyOverride(o);  // after --config, wherever given
  return a;
}

/// The per-scan figures of a run, stage by stage.
struct Timings {
  std::vector<double> total, deskew, features, reg, search, solve, map, kf, rest, elevation;
  double elevation_sum_ms = 0;  ///< the elevation self-calibration (odometry.elevation), all scans
  double raise_sum_ms = 0;      ///< the scans raised by its correction, once applied
  size_t raised = 0;
  void add(const odometry::Result& r) {
    if (r.elevation_ms > 0) elevation.push_back(r.elevation_ms), elevation_sum_ms += r.elevation_ms;
    if (r.elevation_raise_ms > 0) raise_sum_ms += r.elevation_raise_ms, ++raised;
    total.push_back(r.total_ms);
    deskew.push_back(r.deskew_ms);
    features.push_back(r.features_ms);
    reg.push_back(r.registration_ms);
    search.push_back(r.search_ms);
    solve.push_back(r.solve_ms);
    map.push_back(r.map_ms);
    if (r.keyframe) kf.push_back(r.keyframe_ms);
    rest.push_back(r.total_ms - r.deskew_ms - r.features_ms - r.registration_ms - r.map_ms - r.keyframe_ms);
  }
  void print() const {
    std::printf("  per scan [ms]: median %.1f  p99 %.1f  max %.1f  (median de-skew %.1f, features %.1f, "
                "matching %.1f = search %.1f + Ceres %.1f, map %.1f, keyframe cloud %.1f on keyframes, rest %.1f)\n",
                pct(total, 50), pct(total, 99), pct(total, 100), pct(deskew, 50), pct(features, 50),
                pct(reg, 50), pct(search, 50), pct(solve, 50), pct(map, 50), pct(kf, 50), pct(rest, 50));
    const double all_ms = sum(total);
    if (!elevation.empty())
      std::printf(
          "  elevation self-calibration: median %.2f ms, max %.1f ms on %zu keyframes; %.2f ms per scan "
          "on average = %.1f %% of the per-scan median; %.1f %% of the odometry's per-scan mean without it "
          "(%.1f ms)\n",
          pct(elevation, 50), pct(elevation, 100), elevation.size(), elevation_sum_ms / total.size(),
          100 * elevation_sum_ms / total.size() / pct(total, 50),
          100 * elevation_sum_ms / (all_ms - elevation_sum_ms), (all_ms - elevation_sum_ms) / total.size());
    if (raised > 0) {
      const double both = elevation_sum_ms + raise_sum_ms;
      std::printf(
          "  its correction applied to %zu scans: %.2f ms each on average; the estimator and the correction "
          "%.2f ms per scan = %.1f %% of the per-scan median, %.1f %% of the mean without them\n",
          raised, raise_sum_ms / raised, both / total.size(), 100 * both / total.size() / pct(total, 50),
          100 * both / (all_ms - both));
    }
  }
};

/// The odometry core over preloaded events: the trajectory, the timings and the resources.
std::vector<StampedPose> runCore(const std::vector<SensorEvent>& events, const odometry::Params& params,
                                 Timings& timings, eval::Resources& res, double* wall_s) {
  odometry::Odometry odo(params);
  eval::ResourceMonitor mon;
  std::vector<StampedPose> est;
  auto take = [&](const std::vector<odometry::Result>& rs) {
    for (const auto& r : rs) {
      est.push_back({r.utime, r.T_odom_body});
      timings.add(r);
      mon.sample();
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& e : events) {
    if (auto* s = std::get_if<LidarScan>(&e)) take(odo.addScan(*s));
    else if (auto* i = std::get_if<ImuSample>(&e)) take(odo.addImu(*i));
    else if (auto* w = std::get_if<WheelOdom>(&e)) take(odo.addWheel(*w));
  }
  take(odo.flush());
  *wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  res = mon.finish();
  return est;
}

void printAccuracy(const std::vector<StampedPose>& gt, const std::vector<StampedPose>& est) {
  eval::EvalOptions o;
  const auto e = eval::evaluate(gt, est, eval::Pairing::ByTime, o);
  const double end = (e.matched.est.back().T.translation() - e.matched.gt.back().T.translation()).norm();
  o.align = eval::Align::Origin;
  const auto eo = eval::evaluate(gt, est, eval::Pairing::ByTime, o);
  const double end_o = (eo.matched.est.back().T.translation() - eo.matched.gt.back().T.translation()).norm();
  const double dz = e.matched.est.back().T.translation().z() - e.matched.gt.back().T.translation().z();
  std::printf("  end-point error aligned at the first pose %.2f m = %.2f %% of the path\n", end_o,
              100 * end_o / e.path_length_m);
  std::printf("  path %.1f m: ATE RMSE %.3f m (SE3-aligned), end-point error %.2f m = %.2f %%, "
              "height error at the end %.2f m, KITTI t_rel %.3f %% r_rel %.3f deg/100m (%lld segments)\n",
              e.path_length_m, e.ate.stats.rmse, end, 100 * end / e.path_length_m, dz, e.kitti.t_rel_pct,
              e.kitti.r_rel_deg_per_100m, static_cast<long long>(e.kitti.segments));
}

void printAgainstVelocityTrack(const io::KittiSource& kitti, const std::optional<std::vector<StampedPose>>& gt,
                               const std::vector<StampedPose>& est) {
  const auto vel = kitti.velocityReference();
  // Positions only (ATE, SE(3)-aligned, and path length): the track shares the OXTS
  // attitude, whose yaw differs from its own velocity's heading by up to a degree here, so
  // the segment and first-pose metrics against it would measure that instead.
  const auto ev = eval::evaluate(vel, est, eval::Pairing::ByTime, eval::EvalOptions{});
  std::printf("  against the OXTS velocity track (%.2f m long; the estimate %.2f m): ATE RMSE %.3f m\n",
              pathLength(vel), pathLength(est), ev.ate.stats.rmse);
  if (gt) {
    const auto eg = eval::evaluate(*gt, vel, eval::Pairing::ByTime, eval::EvalOptions{});
    std::printf("  the velocity track itself against the OXTS positions: ATE RMSE %.3f m\n", eg.ate.stats.rmse);
  }
}

}  // namespace

int run(int argc, char** argv) {
  const Args a = parseArgs(argc, argv);
  std::unique_ptr<io::EventSource> src;
  const io::KittiSource* kitti = nullptr;
  if (const auto spec = sim::parseSimSpec(a.input)) {
    auto p = sim::ScenarioParams::preset(spec->scenario);
    spec->applyTo(p);
    src = std::make_unique<sim::Simulator>(p);
  } else {
    auto k = std::make_unique<io::KittiSource>(a.input, a.vertical_correction_deg);
    kitti = k.get();
    src = std::move(k);
  }
  std::vector<SensorEvent> events;
  while (auto e = src->next()) events.push_back(std::move(*e));
  const auto gt = src->groundTruth();
  Timings timings;
  eval::Resources res;
  double wall = 0;
  const auto est = runCore(events, odometry::Params::fromYaml(a.cfg.section("odometry")), timings, res, &wall);
  if (!a.tum_out.empty()) {
    writeTum(a.tum_out, est);
    if (gt) writeTum(a.tum_out + ".gt", *gt);
  }
  std::printf("%s: %zu scans in %.1f s\n", src->describe().c_str(), timings.total.size(), wall);
  timings.print();
  std::printf("  CPU %.0f %% of one core over the loop; peak RSS %.0f MiB (includes the preloaded input)\n",
              res.cpu_percent, res.peak_rss_mib);
  if (gt) printAccuracy(*gt, est);
  if (kitti) printAgainstVelocityTrack(*kitti, gt, est);
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_odometry: %s\n", e.what());
    return 1;
  }
}
