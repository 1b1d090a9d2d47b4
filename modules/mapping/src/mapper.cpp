#include "gcslam/mapping/mapper.hpp"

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

Params Params::fromYaml(const config::Section& s) {
  Params p;
  std::vector<double> origin{0, 0, 0};
  s.get("memory_cap_mb", p.memory_cap_mb).get("publish_period_s", p.publish_period_s).get("plots", p.plots)
      .get("sensor_origin_m", origin).get("out_dir", p.out_dir);
  const config::Section c = s.sub("point_map");
  PointMapParams& m = p.cloud;
  c.get("enabled", p.point_map).get("voxel_m", m.voxel_m).get("max_range_m", m.max_range_m)
      .get("min_range_m", m.min_range_m).get("outlier_removal", m.outlier_removal)
      .get("outlier_neighbours", m.outlier_neighbours).get("outlier_std_ratio", m.outlier_std_ratio);
  const config::Section o = s.sub("octomap");
  OccupancyParams& q = p.occupancy;
  o.get("enabled", p.octomap).get("resolution_m", q.resolution_m).get("max_range_m", q.max_range_m)
      .get("free_range_m", q.free_range_m).get("min_range_m", q.min_range_m).get("prob_hit", q.prob_hit).get("prob_miss", q.prob_miss)
      .get("clamp_min", q.clamp_min).get("clamp_max", q.clamp_max).get("occupied_threshold", q.occupied_threshold)
      .get("rebuild_translation_m", q.rebuild_translation_m).get("rebuild_rotation_deg", q.rebuild_rotation_deg)
      .get("block_bits", q.block_bits).get("background", q.background);
  s.checkNoUnknownKeys();
  c.checkNoUnknownKeys();
  o.checkNoUnknownKeys();
  const auto require = [](bool ok, const std::string& key, const char* what) {
    if (!ok) throw config::ConfigError(key + " must be " + what);
  };
  const std::string at = s.path() + ".", cat = c.path() + ".", oat = o.path() + ".";
  require(p.memory_cap_mb >= 0 && p.memory_cap_mb <= 1e6, at + "memory_cap_mb", "in [0, 1e6]");
  require(p.publish_period_s >= 0 && std::isfinite(p.publish_period_s), at + "publish_period_s", ">= 0");
  require(origin.size() == 3 && std::isfinite(origin[0] + origin[1] + origin[2]), at + "sensor_origin_m",
          "a list of 3 finite numbers [m]");
  p.sensor_origin_m = Eigen::Vector3d(origin[0], origin[1], origin[2]);
  m.sensor_origin_body = q.sensor_origin_body = p.sensor_origin_m;
  require(m.voxel_m >= 0.01 && m.voxel_m <= 10, cat + "voxel_m", "in [0.01, 10] m");
  require(m.min_range_m >= 0 && m.max_range_m > m.min_range_m && m.max_range_m <= 1000, cat + "max_range_m",
          "above min_range_m (>= 0) and at most 1000 m");
  require(m.outlier_neighbours >= 1 && m.outlier_neighbours <= 1000, cat + "outlier_neighbours", "in [1, 1000]");
  require(m.outlier_std_ratio > 0 && std::isfinite(m.outlier_std_ratio), cat + "outlier_std_ratio", "positive");
  require(q.resolution_m >= 0.02 && q.resolution_m <= 10, oat + "resolution_m", "in [0.02, 10] m");
  require(q.min_range_m >= 0 && q.max_range_m > q.min_range_m && q.max_range_m <= 500, oat + "max_range_m",
          "above min_range_m (>= 0) and at most 500 m");
  require(q.free_range_m > q.min_range_m && q.free_range_m <= q.max_range_m, oat + "free_range_m",
          "above min_range_m and at most max_range_m");
  require(q.prob_hit > 0.5 && q.prob_hit < 1, oat + "prob_hit", "in (0.5, 1)");
  require(q.prob_miss > 0 && q.prob_miss < 0.5, oat + "prob_miss", "in (0, 0.5)");
  require(q.clamp_min > 0 && q.clamp_min < q.occupied_threshold && q.occupied_threshold < q.clamp_max && q.clamp_max < 1,
          oat + "clamp_min, occupied_threshold and clamp_max", "ordered inside (0, 1)");
  require(q.rebuild_translation_m >= 0 && std::isfinite(q.rebuild_translation_m), oat + "rebuild_translation_m", ">= 0");
  require(q.rebuild_rotation_deg >= 0 && q.rebuild_rotation_deg <= 180, oat + "rebuild_rotation_deg", "in [0, 180]");
  require(q.block_bits >= 3 && q.block_bits <= 10, oat + "block_bits", "in [3, 10]");
  return p;
}

Mapper::Mapper(const Params& p, fs::path dir, bool deterministic)
    : p_(p), dir_(std::move(dir)),
      store_(StoreParams{static_cast<size_t>(p.memory_cap_mb * 1024 * 1024), dir_.empty() ? fs::path() : dir_ / "keyframes"}) {
  if (p_.octomap) {
    OccupancyParams q = p_.occupancy;
    if (deterministic) q.background = false;
    occupancy_ = std::make_unique<OccupancyMap>(q, store_);
  }
}

Eigen::Isometry3d Mapper::mapPose(int64_t id) const {
  if (const auto it = placed_.find(id); it != placed_.end()) return it->second;
  return T_map_odom_ * odom_.at(id);
}

double Mapper::addKeyframe(KeyframeIn k) {
  odom_[k.id] = k.T_odom_body;
  utime_[k.id] = k.utime;
  StoredKeyframe s;
  s.id = k.id;
  s.utime = k.utime;
  s.points = std::move(k.points);
  store_.add(std::move(s));
  double ms = 0;
  if (occupancy_) {
    occupancy_->poll();
    ms = occupancy_->insert(k.id, mapPose(k.id));
  }
  insert_ms_.push_back(ms);
  return ms;
}

void Mapper::setPath(const std::vector<std::pair<int64_t, Eigen::Isometry3d>>& path) {
  int64_t newest = -1;
  for (const auto& [id, T] : path) {
    placed_[id] = T;
    if (odom_.count(id) && id > newest) newest = id;
  }
  if (newest >= 0) T_map_odom_ = placed_.at(newest) * odom_.at(newest).inverse();
  if (occupancy_) {
    occupancy_->poll();
    occupancy_->updatePoses(poses());
  }
}

std::optional<RebuildReport> Mapper::poll() { return occupancy_ ? occupancy_->poll() : std::nullopt; }

bool Mapper::publishDue(int64_t utime) {
  if (!occupancy_ || p_.publish_period_s <= 0) return false;
  if (last_publish_utime_ >= 0 && (utime - last_publish_utime_) < static_cast<int64_t>(p_.publish_period_s * 1e6))
    return false;
  last_publish_utime_ = utime;
  return true;
}

PoseMap Mapper::poses() const {
  PoseMap out;
  for (const auto& [id, T] : odom_) out[id] = mapPose(id);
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

PoseMap readPoses(const fs::path& path) {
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

MapOutputs Mapper::finish() {
  MapOutputs out;
  if (dir_.empty()) return out;
  const PoseMap all = poses();
  if (occupancy_) out.final_rebuild = occupancy_->finalize(all);
  store_.persistAll();
  writePoses(store_.dir() / "poses.csv", all, utime_);
  out.files.push_back(store_.dir());
  std::vector<Point> cloud;
  if (p_.point_map && !all.empty()) {
    cloud = buildPointMap(store_, all, p_.cloud, &out.cloud);
    if (cloud.empty()) {
      GCSLAM_WARN("mapping", "no map points within the point map's ranges: map.pcd not written");
    } else {
      writeCloud(dir_ / "map.pcd", cloud, CloudFormat::Pcd);
      out.files.push_back(dir_ / "map.pcd");
    }
  }
  if (occupancy_) {
    occupancy_->writeBt(dir_ / "map.bt");
    out.files.push_back(dir_ / "map.bt");
    out.octomap_leaves = occupancy_->tree().getNumLeafNodes();
    std::ostringstream r;
    r << "blocks,keyframes,moved,ms\n";
    for (const auto& x : occupancy_->rebuilds()) r << x.blocks << "," << x.keyframes << "," << x.moved << "," << x.ms << "\n";
    writeFileAtomic(dir_ / "octomap_rebuilds.csv", r.str());
  }
  std::ostringstream t;
  t << "keyframe_id,insert_ms\n";
  size_t i = 0;
  for (const auto& [id, T] : odom_) t << id << "," << (i < insert_ms_.size() ? insert_ms_[i++] : 0.0) << "\n";
  writeFileAtomic(dir_ / "mapping_timing.csv", t.str());
  if (p_.plots && !cloud.empty()) {
    try {
      const auto pngs = writeMapPlots(cloud, all, dir_ / "plots");
      out.files.insert(out.files.end(), pngs.begin(), pngs.end());
    } catch (const std::exception& e) {
      GCSLAM_WARN("mapping", "map plots not written: " << e.what());
    }
  }
  return out;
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
    p.occupancy.background = false;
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
