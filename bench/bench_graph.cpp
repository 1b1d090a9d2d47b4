// The pose graph's update time per keyframe, incremental against batch. Usage:
//   bench_graph [--keyframes N] [--mode incremental|batch] [--json FILE] [--times-csv FILE] [--deterministic]
//       a synthetic route (modules/graph/tests/synthetic_route.hpp): a keyframe per metre on
//       hills, turning so that it comes back on itself, with odometry, gravity, a GPS fix every
//       10 keyframes and loop closures where it revisits;
//   bench_graph --g2o FILE [--mode incremental|batch] [--json FILE]
//       a g2o 3D pose graph (VERTEX_SE3:QUAT, EDGE_SE3:QUAT), its poses and edges added in id
//       order as a robot would: the edge to the previous pose as odometry, the others as loops
//       (quadratic loss, no gate: the file's own problem). Reports chi2, the sum of the squared
//       whitened between residuals of every edge at the end, and the same for one standard
//       Ceres solve of the whole file from its initial poses (as Ceres' pose_graph_3d does).
// --json writes {"keyframes", "median_ms", "p99_ms", "max_ms", ...} (with --g2o also "chi2",
// "reference_chi2", "total_s"). --times-csv writes every update's time of the synthetic route
// (keyframes in the graph, ms), which scripts/bench plots. Global solves run on a worker thread and are applied when they
// are done, as live (their timing varies the result a little from run to run); --deterministic
// runs them inline and applies them a fixed 10 keyframes after they start, as `gcslam run` does
// (the update that starts one then includes its solve).

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include "gcslam/common/fs.hpp"
#include "gcslam/graph/g2o.hpp"
#include "gcslam/graph/graph.hpp"
#include "synthetic_route.hpp"

using namespace gcslam;
using namespace gcslam::graph;

namespace {

struct Args {
  int keyframes = 5000;
  std::string mode = "incremental", json, g2o, times_csv;
  bool deterministic = false;  ///< global solves applied at fixed keyframes (as gcslam run does)
};

Args parseArgs(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    auto value = [&](const char* flag) -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(std::string(flag) + " needs a value");
      return argv[++i];
    };
    if (!std::strcmp(argv[i], "--keyframes")) a.keyframes = std::stoi(value("--keyframes"));
    else if (!std::strcmp(argv[i], "--mode")) a.mode = value("--mode");
    else if (!std::strcmp(argv[i], "--json")) a.json = value("--json");
    else if (!std::strcmp(argv[i], "--g2o")) a.g2o = value("--g2o");
    else if (!std::strcmp(argv[i], "--times-csv")) a.times_csv = value("--times-csv");
    else if (!std::strcmp(argv[i], "--deterministic")) a.deterministic = true;
    else throw std::invalid_argument(std::string("unknown argument ") + argv[i]);
  }
  if (a.mode != "incremental" && a.mode != "batch") throw std::invalid_argument("--mode must be incremental or batch");
  if (a.keyframes < 10) throw std::invalid_argument("--keyframes must be at least 10");
  return a;
}

Execution globalSolves(const Args& a) { return a.deterministic ? Execution::Inline : Execution::Background; }

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p / 100 * v.size()))];
}

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// One line per update: the keyframes in the graph after it, its time.
void writeTimes(const std::string& path, const std::vector<double>& ms) {
  std::string csv = "keyframes,ms\n";
  char b[64];
  for (size_t k = 0; k < ms.size(); ++k) {
    std::snprintf(b, sizeof b, "%zu,%.4f\n", k + 1, ms[k]);
    csv += b;
  }
  writeFileAtomic(path, csv);
}

nlohmann::ordered_json runG2o(const Args& a) {
  const G2oGraph file = readG2o(a.g2o);
  Params p = g2oParams();
  p.mode = a.mode;
  PoseGraph graph(p, globalSolves(a));
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<double> ms = replayG2o(file, graph);
  const double total = seconds(t0);
  const double chi2 = g2oChi2(file, posesOf(graph));
  const auto t1 = std::chrono::steady_clock::now();
  const double ref_chi2 = g2oChi2(file, solveG2oAtOnce(file));
  const double ref_s = seconds(t1);
  std::map<int64_t, Eigen::Isometry3d> initial;
  for (const auto& v : file.vertices) initial[v.id] = v.T;
  std::printf("%s, %s: %zu poses, %zu edges (%lld loops added, %lld rejected); chi2 %.4f at the end (initial %.1f); "
              "per pose median %.2f ms, p99 %.2f ms, max %.1f ms; total %.2f s\n",
              a.g2o.c_str(), a.mode.c_str(), file.vertices.size(), file.edges.size(),
              static_cast<long long>(graph.counters().loops_added), static_cast<long long>(graph.counters().loops_rejected),
              chi2, g2oChi2(file, initial), pct(ms, 50), pct(ms, 99), pct(ms, 100), total);
  std::printf("  one standard Ceres solve of the whole file: chi2 %.4f in %.2f s; ours is %+.4f %% of it\n", ref_chi2,
              ref_s, 100 * (chi2 - ref_chi2) / ref_chi2);
  return {{"keyframes", file.vertices.size()}, {"chi2", chi2}, {"reference_chi2", ref_chi2},
          {"median_ms", pct(ms, 50)}, {"p99_ms", pct(ms, 99)}, {"max_ms", pct(ms, 100)}, {"total_s", total}};
}

nlohmann::ordered_json runSynthetic(const Args& a) {
  testing::RouteOptions o;
  o.keyframes = a.keyframes;
  o.gps_every = 10;
  o.loop_radius_m = 3.0;
  o.loop_min_separation = 150;
  // Laps of a 600 m loop, each a little shifted: the route revisits itself every lap.
  o.yaw_rate = [](double s) { return 2 * M_PI / 600.0 + 0.004 * std::sin(s / 30.0); };
  const auto t_build = std::chrono::steady_clock::now();
  const testing::Route r = testing::makeRoute(o);
  const double build_s = seconds(t_build);
  Params p;
  p.mode = a.mode;
  PoseGraph graph(p, globalSolves(a));
  const auto t0 = std::chrono::steady_clock::now();
  const auto results = testing::feed(graph, r);
  const double updates_s = seconds(t0);
  std::vector<double> ms, ms_first_half, ms_last_tenth;
  for (size_t k = 0; k < results.size(); ++k) {
    ms.push_back(results[k].ms);
    if (k >= results.size() * 9 / 10) ms_last_tenth.push_back(results[k].ms);
  }
  if (!a.times_csv.empty()) writeTimes(a.times_csv, ms);
  const auto t1 = std::chrono::steady_clock::now();
  const UpdateResult final_solve = graph.finish();
  const double finish_s = seconds(t1);
  const auto& c = graph.counters();
  std::printf("synthetic route, %s: %d keyframes (built in %.1f s), %lld gravity, %lld GPS (%lld rejected), %lld loops "
              "(%lld rejected, %lld retracted), %lld global solves\n",
              a.mode.c_str(), a.keyframes, build_s, static_cast<long long>(c.gravity), static_cast<long long>(c.gps_added),
              static_cast<long long>(c.gps_rejected), static_cast<long long>(c.loops_added),
              static_cast<long long>(c.loops_rejected), static_cast<long long>(c.loops_retracted),
              static_cast<long long>(c.global_solves));
  std::printf("  per keyframe: median %.2f ms, p99 %.2f ms, max %.1f ms (last tenth: median %.2f ms); updates %.1f s, "
              "final global solve %.2f s\n",
              pct(ms, 50), pct(ms, 99), pct(ms, 100), pct(ms_last_tenth, 50), updates_s, finish_s);
  std::printf("  final solve: %d residuals, cost %.4f\n", final_solve.residuals, graph.cost());
  nlohmann::ordered_json j = {{"keyframes", a.keyframes}, {"median_ms", pct(ms, 50)}, {"p99_ms", pct(ms, 99)},
                              {"max_ms", pct(ms, 100)}, {"last_tenth_median_ms", pct(ms_last_tenth, 50)},
                              {"final_solve_s", finish_s}};
  if (a.mode == "incremental") {
    // The same factors solved at once from the odometry's initial guess: the batch optimum.
    const std::vector<StampedPose> incremental = graph.trajectory();
    const double incremental_cost = graph.cost();
    const UpdateResult batch = graph.solveFromOdometry(500);
    const auto b = graph.trajectory();
    double worst = 0;
    for (size_t k = 0; k < b.size(); ++k) worst = std::max(worst, (b[k].T.translation() - incremental[k].T.translation()).norm());
    std::printf("  against one batch solve of the same factors from the odometry (%.1f s, %d iterations): worst %.4f m "
                "apart; cost %.4f against %.4f\n",
                batch.ms / 1e3, batch.iterations, worst, incremental_cost, graph.cost());
    j["vs_batch_worst_m"] = worst;
  }
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Args a = parseArgs(argc, argv);
    const auto j = a.g2o.empty() ? runSynthetic(a) : runG2o(a);
    if (!a.json.empty()) writeFileAtomic(a.json, j.dump(2) + "\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_graph: %s\n", e.what());
    return 1;
  }
}
