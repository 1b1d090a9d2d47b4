#include "gcslam/eval/plots.hpp"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

#include "gcslam/common/fs.hpp"

namespace gcslam::eval {
namespace fs = std::filesystem;

void runGnuplot(const fs::path& script) {
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0)
    throw std::runtime_error("gnuplot not found: install gnuplot-nox (scripts/setup does)");
  const std::string cmd = "gnuplot '" + script.string() + "' 2>'" + script.string() + ".err'";
  if (std::system(cmd.c_str()) != 0)
    throw std::runtime_error("gnuplot failed on " + script.string() + ": " +
                             readFile(script.string() + ".err"));
  fs::remove(script.string() + ".err");
}

std::string gnuplotHeader(const fs::path& png, const std::string& title, const std::string& xlabel,
                          const std::string& ylabel) {
  return "set terminal pngcairo size 1000,750 font 'Sans,11'\nset output '" + png.string() +
         "'\nset title '" + title + "' noenhanced\nset xlabel '" + xlabel + "'\nset ylabel '" + ylabel +
         "'\nset grid\nset key top left\n";
}

std::vector<fs::path> writeTrajectoryPlots(const Evaluation& e, const fs::path& dir,
                                           const std::string& title) {
  fs::create_directories(dir);
  const fs::path data = dir / "trajectories.dat";
  {
    AtomicFile f(data);
    auto& os = f.stream();
    os << "# distance_m gt_x gt_y gt_z est_x est_y est_z t_s ate_m\n";
    double dist = 0;
    const double t0 = e.matched.gt.empty() ? 0 : e.matched.gt.front().utime * 1e-6;
    for (size_t i = 0; i < e.matched.gt.size(); ++i) {
      const auto& g = e.matched.gt[i].T.translation();
      const auto& s = e.matched.est[i].T.translation();
      if (i > 0) dist += (g - e.matched.gt[i - 1].T.translation()).norm();
      char b[256];
      std::snprintf(b, sizeof b, "%.3f %.4f %.4f %.4f %.4f %.4f %.4f %.3f %.4f\n", dist, g.x(),
                    g.y(), g.z(), s.x(), s.y(), s.z(), e.matched.gt[i].utime * 1e-6 - t0,
                    e.ate.errors[i]);
      os << b;
    }
    f.commit();
  }
  const std::string prefix = title.empty() ? "" : title + ": ";
  const fs::path top = dir / "trajectory_top.png", z = dir / "z_vs_distance.png",
                 ate_png = dir / "ate_over_time.png";
  const fs::path script = dir / "trajectory_plots.gp";
  {
    AtomicFile f(script);
    auto& os = f.stream();
    os << gnuplotHeader(top, prefix + "top view (aligned " + toString(e.align) + ")", "x [m]", "y [m]")
       << "set size ratio -1\nplot '" << data.string()
       << "' using 2:3 with lines lw 2 lc rgb '#404040' title 'ground truth', '' using 5:6 with "
          "lines lw 2 lc rgb '#d62728' title 'estimate'\nset size noratio\nset size 1,1\n"
       << gnuplotHeader(z, prefix + "height along the route", "distance travelled [m]", "z [m]")
       << "plot '" << data.string()
       << "' using 1:4 with lines lw 2 lc rgb '#404040' title 'ground truth', '' using 1:7 with "
          "lines lw 2 lc rgb '#d62728' title 'estimate'\n"
       << gnuplotHeader(ate_png, prefix + "absolute trajectory error", "time [s]", "ATE [m]")
       << "plot '" << data.string() << "' using 8:9 with lines lw 2 lc rgb '#1f77b4' title 'ATE'\n";
    f.commit();
  }
  runGnuplot(script);
  return {top, z, ate_png};
}

fs::path writeTimingPlot(const fs::path& timing_csv, const fs::path& dir) {
  if (!fs::exists(timing_csv)) throw std::runtime_error(timing_csv.string() + " does not exist");
  fs::create_directories(dir);
  const fs::path png = dir / "processing_time.png", script = dir / "timing_plot.gp";
  {
    AtomicFile f(script);
    f.stream() << gnuplotHeader(png, "processing time per scan", "scan", "time [ms]")
               << "set datafile separator ','\nset key autotitle columnhead\n"
               << "plot '" << timing_csv.string()
               << "' using 1:(column('total_ms')) with points pt 7 ps 0.4 lc rgb '#1f77b4' "
                  "title 'total per scan'\n";
    f.commit();
  }
  runGnuplot(script);
  return png;
}

}  // namespace gcslam::eval
