// Reading the run folders scripts/bench made into figures (results.hpp describes the layout).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/fs.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "gcslam/io/kitti.hpp"
#include "results.hpp"

namespace gcslam::bench {
namespace fs = std::filesystem;

const std::vector<Variant>& variants() {
  static const std::vector<Variant> v = {
      {"odometry", "odometry alone"},
      {"loops", "odometry + loops"},
      {"gps", "odometry + GPS"},
      {"gravity_no_block", "odometry + gravity, no tilt-offset block"},
      {"gravity", "odometry + gravity (with the block), no loops, no GPS"},
      {"no_gravity", "full system without gravity (loops + GPS)"},
      {"full", "full system (gravity with the block, loops, GPS)"},
  };
  return v;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

std::pair<double, double> meanAndSpread(const std::vector<double>& v) {
  double sum = 0;
  int n = 0;
  for (double x : v)
    if (std::isfinite(x)) sum += x, ++n;
  if (n == 0) return {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  const double mean = sum / n;
  double ss = 0;
  for (double x : v)
    if (std::isfinite(x)) ss += (x - mean) * (x - mean);
  return {mean, n > 1 ? std::sqrt(ss / (n - 1)) : 0.0};
}

namespace {

/// The truth at each estimate's time (linear in position, slerp in rotation), for the estimates
/// within its span or one sample interval beyond (KITTI's first scan starts before the first OXTS
/// record; interpolatePose extrapolates that far at constant velocity). KITTI's OXTS reference
/// runs on its own clock, 10 Hz like the scans but offset from them, and KISS-ICP stamps sweep
/// middles: nearest-time pairing would pair poses up to 50 ms apart.
std::vector<StampedPose> truthAt(const std::vector<StampedPose>& gt, const std::vector<StampedPose>& est) {
  std::vector<StampedPose> out;
  if (gt.size() < 2) return gt;
  const int64_t first = gt.front().utime - (gt[1].utime - gt[0].utime);
  const int64_t last = gt.back().utime + (gt.back().utime - gt[gt.size() - 2].utime);
  for (const auto& e : est)
    if (e.utime >= first && e.utime <= last) out.push_back(io::interpolatePose(gt, e.utime));
  return out;
}

}  // namespace

TrajectoryFigures trajectoryFigures(const fs::path& gt, const fs::path& est, bool interpolate_truth,
                                    eval::Align height_align) {
  eval::Evaluation se3, level;
  try {
    std::vector<StampedPose> truth = eval::readTrajectory(gt);
    const std::vector<StampedPose> estimate = eval::readTrajectory(est);
    if (interpolate_truth) truth = truthAt(truth, estimate);
    eval::EvalOptions o;
    o.align = eval::Align::SE3;
    se3 = eval::evaluate(truth, estimate, eval::Pairing::ByTime, o);
    o.align = height_align;
    level = eval::evaluate(truth, estimate, eval::Pairing::ByTime, o);
  } catch (const std::exception& e) {
    throw std::runtime_error(est.string() + " against " + gt.string() + ": " + e.what());
  }
  TrajectoryFigures f;
  f.ate_rmse_m = se3.ate.stats.rmse;
  f.ate_max_m = se3.ate.stats.max;
  f.ate_min_m = se3.ate.stats.min;
  std::vector<double> dz;
  for (size_t i = 0; i < se3.matched.gt.size(); ++i)
    dz.push_back(se3.matched.est[i].T.translation().z() - se3.matched.gt[i].T.translation().z());
  f.z_rmse_m = eval::statsOf(dz).rmse;
  f.start_end_height_err_m = level.z.start_end_height_m - level.z.gt_start_end_height_m;
  f.worst_height_err_m = level.z.abs_err.max;
  // A route shorter than every segment length has no KITTI metric (not 0 %).
  const bool segments = se3.kitti.segments > 0;
  f.t_rel_pct = segments ? se3.kitti.t_rel_pct : std::nan("");
  f.r_rel_deg_per_100m = segments ? se3.kitti.r_rel_deg_per_100m : std::nan("");
  f.kitti_segments = se3.kitti.segments;
  f.path_length_m = se3.path_length_m;
  f.poses = static_cast<int64_t>(se3.matched.gt.size());
  return f;
}

namespace {

/// timing.csv: scan,utime,input_ms,<module>_ms...,total_ms.
void readTiming(const fs::path& csv, RunCost& c) {
  std::ifstream in(csv);
  if (!in) throw std::runtime_error(csv.string() + ": cannot be read");
  std::string line;
  std::getline(in, line);
  std::vector<std::string> columns;
  {
    std::stringstream ss(line);
    for (std::string col; std::getline(ss, col, ',');) columns.push_back(col);
  }
  if (columns.size() < 4 || columns[0] != "scan" || columns[1] != "utime" || columns.back() != "total_ms")
    throw std::runtime_error(csv.string() + ": not a timing table (header '" + line + "')");
  std::vector<std::vector<double>> values(columns.size());
  double first_utime = 0, last_utime = 0;
  int64_t rows = 0;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::vector<double> row;
    for (std::string cell; std::getline(ss, cell, ',');) row.push_back(std::strtod(cell.c_str(), nullptr));
    if (row.size() != columns.size())
      throw std::runtime_error(csv.string() + ": row " + std::to_string(rows + 2) + " has " +
                               std::to_string(row.size()) + " values, the header " + std::to_string(columns.size()));
    if (rows == 0) first_utime = row[1];
    last_utime = row[1];
    for (size_t k = 2; k < row.size(); ++k) values[k].push_back(row[k]);
    ++rows;
  }
  c.scans = rows;
  c.data_s = rows > 1 ? (last_utime - first_utime) * 1e-6 : 0;
  double all = 0, backend = 0;
  for (size_t k = 2; k < columns.size(); ++k) {
    std::string name = columns[k].substr(0, columns[k].size() - 3);  // "_ms"
    c.per_scan_ms[name] = {percentile(values[k], 0.5), percentile(values[k], 0.99)};
    double sum = 0, worst = 0;
    for (double x : values[k]) sum += x, worst = std::max(worst, x);
    c.per_scan_max_ms[name] = worst;
    c.sum_ms[name] = sum;
    if (name == "total")
      all = sum;
    else if (name != "input" && name != "odometry")
      backend += sum;
  }
  c.backend_share = all > 0 ? backend / all : 0;
}

}  // namespace

RunCost runCost(const fs::path& run) {
  RunCost c;
  const auto j = nlohmann::json::parse(readFile(run / "resources.json"));
  c.wall_s = j.at("wall_s").get<double>();
  c.cpu_s = j.at("user_s").get<double>() + j.at("sys_s").get<double>();
  c.cpu_percent = j.at("cpu_percent").get<double>();
  c.peak_rss_mib = j.at("peak_rss_mib").get<double>();
  readTiming(run / "timing.csv", c);
  return c;
}

LoopFigures loopFigures(const fs::path& json) {
  LoopFigures f;
  try {
    const auto j = nlohmann::json::parse(readFile(json));
    // NaN is written as null (no loops, no revisits, no verification).
    const auto real = [&](const char* key) {
      return j.at(key).is_null() ? std::numeric_limits<double>::quiet_NaN() : j.at(key).get<double>();
    };
    f.keyframes = j.at("keyframes").get<int64_t>();
    f.revisits = j.at("revisits").get<int64_t>();
    f.attempts = j.at("attempts").get<int64_t>();
    f.accepted = j.at("accepted").get<int64_t>();
    f.wrong = j.at("wrong").get<int64_t>();
    f.precision_pct = real("precision_pct");
    f.recall_pct = real("recall_pct");
    f.worst_error_m = real("worst_error_m");
    f.worst_error_deg = real("worst_error_deg");
    f.verify_median_ms = real("verify_median_ms");
  } catch (const std::exception& e) {
    throw std::runtime_error(json.string() + ": " + e.what());
  }
  return f;
}

namespace {

Cell cellOf(const fs::path& gt, const fs::path& run, bool with_cost, bool interpolate_truth = false,
            eval::Align height_align = eval::Align::OriginYaw) {
  Cell c;
  if (!fs::exists(run)) {
    c.missing = run.string() + (with_cost ? " was not made (see experiments.tsv)" : " is missing");
    return c;
  }
  try {
    c.traj =
        trajectoryFigures(gt, fs::is_directory(run) ? run / "trajectory.tum" : run, interpolate_truth, height_align);
  } catch (const std::exception& e) {
    c.missing = e.what();
  }
  if (!with_cost || !fs::is_directory(run)) return c;
  try {
    c.cost = runCost(run);
  } catch (const std::exception& e) {
    c.missing += (c.missing.empty() ? "" : "; ") + std::string(e.what());
  }
  if (!fs::exists(run / "loops.json")) return c;
  try {
    c.loops = loopFigures(run / "loops.json");
  } catch (const std::exception& e) {
    c.missing += (c.missing.empty() ? "" : "; ") + std::string(e.what());
  }
  return c;
}

std::vector<int> seedsIn(const fs::path& dir) {
  std::vector<int> seeds;
  if (!fs::is_directory(dir)) return seeds;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (e.is_directory() && name.rfind("seed", 0) == 0) seeds.push_back(std::atoi(name.c_str() + 4));
  }
  std::sort(seeds.begin(), seeds.end());
  return seeds;
}

Scenario scenarioOf(const fs::path& dir, const std::string& id, const std::string& label) {
  Scenario s{id, label, seedsIn(dir), {}};
  for (const auto& v : variants())
    for (int seed : s.seeds) {
      const fs::path base = dir / ("seed" + std::to_string(seed));
      s.cells[v.id].push_back(cellOf(base / "gt.tum", base / v.id, /*with_cost=*/true));
    }
  return s;
}

std::vector<ExperimentLog> readExperiments(const fs::path& tsv) {
  std::vector<ExperimentLog> out;
  std::ifstream in(tsv);
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, '\t');) f.push_back(x);
    if (f.size() < 5) continue;
    out.push_back({f[0], f[1], f[3], f[4], std::strtod(f[2].c_str(), nullptr)});
  }
  return out;
}

std::string firstLineOf(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  return line;
}

}  // namespace

Results collect(const fs::path& work, const fs::path& data_dir) {
  Results r;
  r.work = work;
  r.data_dir = data_dir.string();
  r.commit = firstLineOf(work / "commit.txt");
  r.machine = firstLineOf(work / "machine.txt");
  r.mode = firstLineOf(work / "mode.txt");
  r.experiments = readExperiments(work / "experiments.tsv");
  for (const auto& [id, label] :
       std::vector<std::pair<std::string, std::string>>{{"park", "simulated park (VLP-16, closed loop)"},
                                                        {"farm", "simulated farm (RS-16, RTK GPS)"},
                                                        {"urban", "simulated urban (HDL-64E)"}})
    if (fs::is_directory(work / id)) r.scenarios.push_back(scenarioOf(work / id, id, label));
  r.kitti_absent = firstLineOf(work / "kitti" / "absent.txt");
  for (const auto& [id, label] :
       std::vector<std::pair<std::string, std::string>>{{"corrected", "KITTI 0013 (0.205 deg beam correction)"},
                                                        {"uncorrected", "KITTI 0013 without the beam correction"}}) {
    const fs::path dir = work / "kitti" / id;
    if (!fs::is_directory(dir)) continue;
    Scenario s{id, label, {0}, {}};
    for (const auto& v : variants()) s.cells[v.id].push_back(cellOf(dir / "gt.tum", dir / v.id, true, true));
    r.kitti.push_back(std::move(s));
  }
  // A peer without an IMU keeps its first scan's attitude, not a levelled one: its heights are
  // compared aligned at the whole first pose (decision 39 explains the difference).
  const fs::path peers = data_dir / "peers" / "kiss_icp";
  const auto origin = eval::Align::Origin;
  if (fs::is_directory(work / "kitti" / "corrected"))
    r.peers["kitti_corrected"] =
        cellOf(work / "kitti/corrected/gt.tum", peers / "kitti_0013_body.tum", false, true, origin);
  if (fs::is_directory(work / "kitti" / "uncorrected"))
    r.peers["kitti_uncorrected"] = cellOf(work / "kitti/uncorrected/gt.tum",
                                          peers / "kitti_0013_no_vertical_correction_body.tum", false, true, origin);
  if (firstLineOf(work / "park" / "full_route.txt") == "yes")
    r.peers["park_seed1"] = cellOf(work / "park/seed1/gt.tum", peers / "park_seed1_body.tum", false, false, origin);
  for (const char* id : {"park", "farm", "urban", "kitti"}) {
    const fs::path run = work / "cost" / id;
    if (!fs::exists(run)) continue;
    r.cost[id] = cellOf(run / "gt.tum", run, true);
  }
  return r;
}

}  // namespace gcslam::bench
