#include "gcslam/mapping/map_files.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/timer.hpp"
#include "gcslam/eval/plots.hpp"

namespace gcslam::mapping {
namespace fs = std::filesystem;

WrittenMap writeMapFiles(const fs::path& dir, const FinishedMap& map, const Mapper& mapper) {
  WrittenMap out;
  writePoses(mapper.store().dir() / "poses.csv", map.poses, map.utimes);
  out.files.push_back(mapper.store().dir());
  if (mapper.params().point_map && !map.poses.empty()) {
    if (map.cloud.empty()) {
      GCSLAM_WARN("mapping", "no map points within the point map's ranges: map.pcd not written");
    } else {
      writeCloud(dir / "map.pcd", map.cloud, CloudFormat::Pcd);
      out.files.push_back(dir / "map.pcd");
    }
  }
  if (const OccupancyMap* occupancy = mapper.occupancy()) {
    occupancy->writeBt(dir / "map.bt");
    out.files.push_back(dir / "map.bt");
    out.octomap_leaves = occupancy->tree().getNumLeafNodes();
    std::ostringstream r;
    r << "blocks,keyframes,moved,ms,at_end\n";
    for (const auto& x : occupancy->rebuilds())
      r << x.blocks << "," << x.keyframes << "," << x.moved << "," << x.ms << "," << int(x.at_end) << "\n";
    writeFileAtomic(dir / "octomap_rebuilds.csv", r.str());
  }
  std::ostringstream t;
  t << "keyframe_id,insert_ms\n";
  for (const auto& [id, ms] : map.insert_ms) t << id << "," << ms << "\n";
  writeFileAtomic(dir / "mapping_timing.csv", t.str());
  if (mapper.params().plots && !map.cloud.empty()) {
    try {
      const auto pngs = writeMapPlots(map.cloud, map.poses, dir / "plots");
      out.files.insert(out.files.end(), pngs.begin(), pngs.end());
    } catch (const std::exception& e) {
      GCSLAM_WARN("mapping", "map plots not written: " << e.what());
    }
  }
  return out;
}

void writePoses(const fs::path& path, const PoseMap& poses, const std::map<int64_t, int64_t>& utimes) {
  std::ostringstream os;
  os << "# keyframe poses T_map_body: id,utime,x,y,z,qw,qx,qy,qz\n";
  for (const auto& [id, T] : poses) {
    const Eigen::Quaterniond q(T.linear());
    const Eigen::Vector3d t = T.translation();
    char b[400];
    std::snprintf(b, sizeof b, "%lld,%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", static_cast<long long>(id),
                  static_cast<long long>(utimes.count(id) ? utimes.at(id) : 0), t.x(), t.y(), t.z(), q.w(), q.x(),
                  q.y(), q.z());
    os << b;
  }
  writeFileAtomic(path, os.str());
}

PoseMap readPoses(const fs::path& path, std::map<int64_t, int64_t>* utimes) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path.string() + ": cannot open (a run of gcslam with the mapping module writes it)");
  PoseMap out;
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    ++n;
    if (line.empty() || line[0] == '#') continue;
    long long id = 0, utime = 0;
    double v[7];
    if (std::sscanf(line.c_str(), "%lld,%lld,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &id, &utime, &v[0], &v[1], &v[2], &v[3],
                    &v[4], &v[5], &v[6]) != 9)
      throw std::runtime_error(path.string() + ":" + std::to_string(n) + ": expected id,utime,x,y,z,qw,qx,qy,qz");
    const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
    if (!std::isfinite(v[0] + v[1] + v[2]) || !(std::abs(q.norm() - 1) < 1e-6))
      throw std::runtime_error(path.string() + ":" + std::to_string(n) + ": not a pose (non-finite or not a unit quaternion)");
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = q.toRotationMatrix();
    T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    if (!out.emplace(id, T).second) throw std::runtime_error(path.string() + ":" + std::to_string(n) + ": keyframe " + std::to_string(id) + " twice");
    if (utimes) (*utimes)[id] = utime;
  }
  if (out.empty()) throw std::runtime_error(path.string() + ": no poses");
  return out;
}

std::vector<fs::path> writeMapPlots(const std::vector<Point>& map, const PoseMap& trajectory, const fs::path& dir,
                                    size_t max_points) {
  fs::create_directories(dir);
  const fs::path points = dir / "map_points.dat", traj = dir / "map_trajectory.dat";
  {
    AtomicFile f(points);
    auto& os = f.stream();
    const size_t step = std::max<size_t>(1, (map.size() + max_points - 1) / std::max<size_t>(1, max_points));
    os << "# x y z [m] of every " << step << " map point(s)\n";
    char b[96];
    for (size_t i = 0; i < map.size(); i += step) {
      std::snprintf(b, sizeof b, "%.3f %.3f %.3f\n", map[i].x, map[i].y, map[i].z);
      os << b;
    }
    f.commit();
  }
  {
    AtomicFile f(traj);
    auto& os = f.stream();
    os << "# x y z [m] of the keyframes\n";
    char b[96];
    for (const auto& [id, T] : trajectory) {
      std::snprintf(b, sizeof b, "%.3f %.3f %.3f\n", T.translation().x(), T.translation().y(), T.translation().z());
      os << b;
    }
    f.commit();
  }
  const fs::path top = dir / "map_top.png", side = dir / "map_side.png", script = dir / "map_plots.gp";
  {
    AtomicFile f(script);
    auto& os = f.stream();
    const std::string plot = "plot '" + points.string() + "' using %s:3 with dots lc palette notitle, '" + traj.string() +
                             "' using %s with lines lw 2 lc rgb '#d62728' title 'trajectory'\n";
    char b[2048];
    os << eval::gnuplotHeader(top, "map: top view, coloured by height", "x [m]", "y [m]")
       << "set size ratio -1\nset palette rgbformulae 33,13,10\nset cblabel 'z [m]'\n";
    std::snprintf(b, sizeof b, plot.c_str(), "1:2", "1:2");
    os << b << "set size noratio\nset size 1,1\n"
       << eval::gnuplotHeader(side, "map: side view (x against height; a bent map shows here)", "x [m]", "z [m]")
       << "set palette rgbformulae 33,13,10\nset cblabel 'z [m]'\n";
    std::snprintf(b, sizeof b, plot.c_str(), "1:3", "1:3");
    os << b;
    f.commit();
  }
  eval::runGnuplot(script);
  return {top, side};
}

ReexportReport reexport(const fs::path& run_dir, const fs::path& out, Params p) {
  ReexportReport r;
  ScopedTimer timer(&r.ms);
  const auto opened = KeyframeStore::open(run_dir / "keyframes");
  const KeyframeStore& store = *opened;
  const PoseMap poses = readPoses(run_dir / "keyframes" / "poses.csv");
  for (const auto& [id, T] : poses)
    if (!store.contains(id))
      throw std::runtime_error((run_dir / "keyframes").string() + ": poses.csv names keyframe " + std::to_string(id) +
                               " but its file is missing");
  r.keyframes = poses.size();
  const std::string ext = out.extension().string();
  if (ext == ".pcd" || ext == ".ply") {
    const auto cloud = buildPointMap(store, poses, p.cloud);
    if (cloud.empty()) throw std::runtime_error("no map points within the point map's ranges");
    writeCloud(out, cloud, ext == ".pcd" ? CloudFormat::Pcd : CloudFormat::Ply);
    r.points = cloud.size();
  } else if (ext == ".bt") {
    OccupancyMap map(p.occupancy, store);
    for (const auto& [id, T] : poses) map.insert(id, T);
    map.writeBt(out);
    r.leaves = map.tree().getNumLeafNodes();
  } else {
    throw std::runtime_error(out.string() + ": unknown map format (use .pcd, .ply or .bt)");
  }
  return r;
}

}  // namespace gcslam::mapping
