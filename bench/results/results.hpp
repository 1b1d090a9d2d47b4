#pragma once
// `bench_results`: the tables, plots and results.json of `scripts/bench` from the run folders it
// made. The layout of the work folder (scripts/bench writes it, this reads it):
//   WORK/experiments.tsv                 one line per experiment: name, status, seconds, log, command
//   WORK/<scenario>/seed<N>/gt.tum        the scenario's truth for that seed
//   WORK/<scenario>/seed<N>/<variant>/    a run folder (trajectory.tum, resources.json, ...)
//   WORK/kitti/<import>/gt.tum, WORK/kitti/<import>/<variant>/   (import: corrected, uncorrected)
//   WORK/<scenario>/seed<N>/{loops,full}/loops.json   bench_scancontext --eval: the loops against the truth
//   WORK/cost/<scenario>/                 the whole stack at once (timing.csv, resources.json)
//   WORK/graph/{incremental,batch}.csv    bench_graph --times-csv: keyframes, update ms
//   WORK/maps/{gravity,no_gravity}/plots/map_side.png   the park's side view
//   WORK/{commit,machine,mode}.txt, WORK/park/full_route.txt (yes: the park's peer applies),
//   WORK/kitti/absent.txt (where the KITTI drive was looked for, when it was not found)
#include <filesystem>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "gcslam/eval/metrics.hpp"

namespace gcslam::bench {

/// The figures of one trajectory against its truth. Height figures are aligned at the first
/// position and yaw (origin-yaw, decision 39: a levelled map keeps its own tilt); the ATE, the
/// z RMSE and the KITTI metric after an SE(3) fit.
struct TrajectoryFigures {
  double ate_rmse_m = 0, ate_max_m = 0, ate_min_m = 0;
  double z_rmse_m = 0;                ///< [m] after the SE(3) fit
  double start_end_height_err_m = 0;  ///< [m] (z_end - z_start) estimated minus true
  double worst_height_err_m = 0;      ///< [m] largest |z_est - z_gt| along the route
  double t_rel_pct = 0, r_rel_deg_per_100m = 0;
  int64_t kitti_segments = 0;
  double path_length_m = 0;
  int64_t poses = 0;
};

/// What it cost: from a run folder's resources.json and timing.csv.
struct RunCost {
  double wall_s = 0, cpu_s = 0, cpu_percent = 0, peak_rss_mib = 0;
  double data_s = 0;  ///< [s] the input's span (first to last scan stamp)
  int64_t scans = 0;
  /// Per module (and "input", "total"): per-scan median and p99 [ms].
  std::map<std::string, std::pair<double, double>> per_scan_ms;
  std::map<std::string, double> per_scan_max_ms, sum_ms;  ///< per module: the worst scan, the whole run
  double backend_share = 0;  ///< the modules other than input and odometry, of the total time
  double realTimeFactor() const { return wall_s > 0 ? data_s / wall_s : 0; }
};

/// The loop closures of a run against the truth (bench_scancontext --eval's loops.json): a revisit
/// is a keyframe with an older one outside the detector's exclusion window within 5 m in truth; a
/// loop is wrong when its T_from_to is more than 1 m or 2 deg from the truth.
struct LoopFigures {
  int64_t keyframes = 0, revisits = 0, attempts = 0, accepted = 0, wrong = 0;
  double precision_pct = 0, recall_pct = 0;  ///< NaN without loops / without revisits
  double worst_error_m = 0, worst_error_deg = 0;
  double verify_median_ms = 0;  ///< NaN without a verification
};

/// One run folder's figures, or why there are none.
struct Cell {
  std::optional<TrajectoryFigures> traj;
  std::optional<RunCost> cost;
  std::optional<LoopFigures> loops;  ///< the configurations with loop closure, when evaluated
  std::string missing;  ///< empty when the figures are there
};

/// A configuration of the stack (a row of the tables).
struct Variant {
  std::string id, label;
};
/// The configurations scripts/bench runs, in table order.
const std::vector<Variant>& variants();

struct Scenario {
  std::string id, label;
  std::vector<int> seeds;
  /// variant id -> one cell per seed (in `seeds` order).
  std::map<std::string, std::vector<Cell>> cells;
};

struct ExperimentLog {
  std::string name, status, log, command;
  double seconds = 0;
};

struct Results {
  std::filesystem::path work;
  std::string commit, machine, mode, data_dir;
  std::vector<ExperimentLog> experiments;
  std::vector<Scenario> scenarios;    ///< park, farm, urban (simulated, over seeds)
  std::vector<Scenario> kitti;        ///< corrected and uncorrected imports (one "seed": 0)
  std::string kitti_absent;           ///< why the KITTI rows are empty, or empty
  std::map<std::string, Cell> peers;  ///< "kitti_corrected", "kitti_uncorrected", "park_seed1"
  std::map<std::string, Cell> cost;   ///< per scenario: the whole stack at once
};

/// Figures of `est` against `gt`, paired by time within 10 ms, or with `interpolate_truth` against
/// the truth interpolated at each estimate's time; heights aligned by `height_align`. Throws
/// std::runtime_error naming the files.
TrajectoryFigures trajectoryFigures(const std::filesystem::path& gt, const std::filesystem::path& est,
                                    bool interpolate_truth = false, eval::Align height_align = eval::Align::OriginYaw);
/// Cost figures of a finished run folder. Throws std::runtime_error naming the file.
RunCost runCost(const std::filesystem::path& run);
/// bench_scancontext --eval's JSON. Throws std::runtime_error naming the file.
LoopFigures loopFigures(const std::filesystem::path& json);

/// Reads everything scripts/bench left in `work`.
Results collect(const std::filesystem::path& work, const std::filesystem::path& data_dir);

nlohmann::ordered_json toJson(const Results& r);
/// RESULTS.md: every table, with the commands and the machine.
std::string resultsMarkdown(const Results& r, const std::vector<std::string>& plots);
/// Writes the PNG plots into `out`; returns their file names (those that could be made).
std::vector<std::string> writePlots(const Results& r, const std::filesystem::path& out);

/// One configuration against the full system over the seeds both have: paired Wilcoxon and t
/// tests, the mean difference, Cohen's d_z and the rank-biserial correlation.
nlohmann::ordered_json significanceOf(const std::vector<Cell>& ablation, const std::vector<Cell>& full,
                                      const std::function<double(const Cell&)>& get);

/// Mean and sample standard deviation of the finite values.
std::pair<double, double> meanAndSpread(const std::vector<double>& v);
double percentile(std::vector<double> v, double q);

}  // namespace gcslam::bench
