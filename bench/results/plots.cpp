// The PNG plots of RESULTS.md, through gnuplot (the data and scripts are kept beside them in
// WORK/plots, so a plot can be restyled and re-run by hand).
#include "gcslam/eval/plots.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "results.hpp"

namespace gcslam::bench {
namespace fs = std::filesystem;
namespace {

/// The configurations drawn on the park's plots (the full system without gravity is table 5's).
const std::vector<std::string> kDrawn = {"odometry", "loops", "gps", "gravity_no_block", "gravity", "full"};

std::string labelOf(const std::string& id) {
  for (const auto& v : variants())
    if (v.id == id) return v.label;
  return id;
}

/// Per matched pose: distance along the truth [m], time [s], height error origin-yaw [m], ATE se3 [m].
struct Series {
  std::string id;
  fs::path data;
};

std::vector<Series> writeParkSeries(const Results& r, const fs::path& dir, int seed) {
  std::vector<Series> out;
  const fs::path base = r.work / "park" / ("seed" + std::to_string(seed));
  for (const auto& id : kDrawn) {
    try {
      eval::EvalOptions o;
      o.align = eval::Align::OriginYaw;
      const auto level = eval::evaluateFiles(base / "gt.tum", base / id / "trajectory.tum", o);
      o.align = eval::Align::SE3;
      const auto se3 = eval::evaluateFiles(base / "gt.tum", base / id / "trajectory.tum", o);
      const fs::path data = dir / ("park_" + id + ".dat");
      AtomicFile f(data);
      f.stream() << "# distance_m time_s height_error_m ate_m\n";
      double dist = 0;
      const double t0 = level.matched.gt.front().utime * 1e-6;
      for (size_t i = 0; i < level.matched.gt.size() && i < se3.ate.errors.size(); ++i) {
        if (i > 0) dist += (level.matched.gt[i].T.translation() - level.matched.gt[i - 1].T.translation()).norm();
        const double dz = level.matched.est[i].T.translation().z() - level.matched.gt[i].T.translation().z();
        char b[128];
        std::snprintf(b, sizeof b, "%.2f %.2f %.4f %.4f\n", dist, level.matched.gt[i].utime * 1e-6 - t0, dz,
                      se3.ate.errors[i]);
        f.stream() << b;
      }
      f.commit();
      out.push_back({id, data});
    } catch (const std::exception& e) {
      GCSLAM_WARN("bench", "park plot without " << id << ": " << e.what());
    }
  }
  return out;
}

std::string plotLines(const std::vector<Series>& series, const std::string& columns) {
  std::string s;
  for (const auto& x : series)
    s += (s.empty() ? "plot " : ", ") +
         ("'" + x.data.string() + "' using " + columns + " with lines lw 2 title '" + labelOf(x.id) + "'");
  return s;
}

std::optional<std::string> heightPlot(const std::vector<Series>& series, const fs::path& dir, const fs::path& out,
                                      int seed) {
  if (series.empty()) return std::nullopt;
  const fs::path png = out / "park_height.png";
  const fs::path script = dir / "park_height.gp";
  writeFileAtomic(script, eval::gnuplotHeader(png,
                                              "Park, seed " + std::to_string(seed) +
                                                  " (the worst odometry): height error along the route, first "
                                                  "position and yaw aligned",
                                              "distance travelled [m]", "height error [m]") +
                              "set key outside bottom center horizontal maxcols 2\n"
                              "set yrange [*<-2.5:2.5<*]\n"
                              "set arrow from graph 0, first 2 to graph 1, first 2 nohead dt 2 lc rgb 'red'\n"
                              "set arrow from graph 0, first -2 to graph 1, first -2 nohead dt 2 lc rgb 'red'\n"
                              "set label 'the 2 m line' at graph 0.01, first 2.15 tc rgb 'red'\n" +
                              plotLines(series, "1:3") + "\n");
  eval::runGnuplot(script);
  return png.filename().string();
}

std::optional<std::string> atePlot(const std::vector<Series>& series, const fs::path& dir, const fs::path& out,
                                   int seed) {
  if (series.empty()) return std::nullopt;
  const fs::path png = out / "park_ate_over_time.png";
  const fs::path script = dir / "park_ate.gp";
  writeFileAtomic(script, eval::gnuplotHeader(png, "Park, seed " + std::to_string(seed) + ": ATE over time (SE(3) fit)",
                                              "time [s]", "position error [m]") +
                              "set key outside bottom center horizontal maxcols 2\n" + plotLines(series, "2:4") + "\n");
  eval::runGnuplot(script);
  return png.filename().string();
}

/// bench_graph --times-csv: keyframes,ms per update; binned to the median of each bin.
bool binnedGraphTimes(const fs::path& csv, const fs::path& data) {
  std::ifstream in(csv);
  if (!in) return false;
  std::vector<std::pair<double, double>> rows;
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    double k = 0, ms = 0;
    if (std::sscanf(line.c_str(), "%lf,%lf", &k, &ms) == 2) rows.emplace_back(k, ms);
  }
  if (rows.empty()) return false;
  const size_t bin = std::max<size_t>(1, rows.size() / 40);
  AtomicFile f(data);
  f.stream() << "# keyframes median_ms max_ms\n";
  for (size_t i = 0; i < rows.size(); i += bin) {
    std::vector<double> ms;
    double worst = 0;
    for (size_t k = i; k < std::min(rows.size(), i + bin); ++k)
      ms.push_back(rows[k].second), worst = std::max(worst, rows[k].second);
    f.stream() << rows[std::min(rows.size() - 1, i + bin - 1)].first << " " << percentile(ms, 0.5) << " " << worst
               << "\n";
  }
  f.commit();
  return true;
}

std::optional<std::string> graphPlot(const Results& r, const fs::path& dir, const fs::path& out) {
  std::string plot;
  for (const char* mode : {"incremental", "batch"}) {
    const fs::path data = dir / (std::string("graph_") + mode + ".dat");
    if (!binnedGraphTimes(r.work / "graph" / (std::string(mode) + ".csv"), data)) continue;
    plot += (plot.empty() ? "plot " : ", ") +
            ("'" + data.string() + "' using 1:2 with linespoints lw 2 title '" + mode + ", median per bin'");
  }
  if (plot.empty()) return std::nullopt;
  const fs::path png = out / "graph_update_time.png";
  const fs::path script = dir / "graph_update_time.gp";
  writeFileAtomic(script, eval::gnuplotHeader(png, "Pose graph: update time per keyframe, incremental against batch",
                                              "keyframes in the graph", "update time [ms] (log scale)") +
                              "set logscale y\n" + plot + "\n");
  eval::runGnuplot(script);
  return png.filename().string();
}

/// The seed whose odometry alone ends farthest from its start height: the warping made visible.
int mostWarpedSeed(const Scenario& s) {
  int seed = s.seeds.front();
  double worst = -1;
  const auto& cells = s.cells.at("odometry");
  for (size_t i = 0; i < cells.size() && i < s.seeds.size(); ++i)
    if (cells[i].traj && std::fabs(cells[i].traj->start_end_height_err_m) > worst) {
      worst = std::fabs(cells[i].traj->start_end_height_err_m);
      seed = s.seeds[i];
    }
  return seed;
}

}  // namespace

std::vector<std::string> writePlots(const Results& r, const fs::path& out) {
  std::vector<std::string> made;
  const fs::path dir = r.work / "plots";
  fs::create_directories(dir);
  fs::create_directories(out);
  // A plot that cannot be made is warned about; the tables do not depend on it.
  auto attempt = [&](const char* what, const std::function<std::optional<std::string>()>& plot) {
    try {
      if (const auto png = plot()) made.push_back(*png);
    } catch (const std::exception& e) {
      GCSLAM_WARN("bench", what << " not plotted: " << e.what());
    }
  };
  for (const auto& s : r.scenarios)
    if (s.id == "park" && !s.seeds.empty()) {
      const int seed = mostWarpedSeed(s);
      const auto series = writeParkSeries(r, dir, seed);
      attempt("the park's heights", [&] { return heightPlot(series, dir, out, seed); });
      attempt("the park's ATE", [&] { return atePlot(series, dir, out, seed); });
    }
  attempt("the graph's update times", [&] { return graphPlot(r, dir, out); });
  for (const char* id : {"gravity", "no_gravity"})
    attempt("the park's side view", [&]() -> std::optional<std::string> {
      const fs::path side = r.work / "maps" / id / "plots" / "map_side.png";
      if (!fs::exists(side)) return std::nullopt;
      const std::string name = std::string("park_map_side_") + id + ".png";
      const fs::path temp = out / (name + ".tmp.copy");
      fs::copy_file(side, temp, fs::copy_options::overwrite_existing);
      renameDurably(temp, out / name);
      return name;
    });
  return made;
}

}  // namespace gcslam::bench
