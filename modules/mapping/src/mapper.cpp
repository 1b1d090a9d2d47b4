#include "gcslam/mapping/mapper.hpp"

#include <malloc.h>

#include <cmath>
#include <stdexcept>


namespace gcslam::mapping {
namespace fs = std::filesystem;

Params Params::fromYaml(const config::Section& s) {
  Params p;
  std::vector<double> origin{0, 0, 0};
  s.get("memory_cap_mb", p.memory_cap_mb).get("publish_period_s", p.publish_period_s).get("plots", p.plots)
      .get("sensor_origin_m", origin).get("out_dir", p.out_dir)
      .get("queue_keyframes", p.queue_keyframes).get("queue_paths", p.queue_paths);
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
      .get("rebuild_period_s", q.rebuild_period_s).get("rebuild_threads", q.rebuild_threads)
      .get("block_bits", q.block_bits).get("background", p.octomap_background);
  s.checkNoUnknownKeys();
  c.checkNoUnknownKeys();
  o.checkNoUnknownKeys();
  const auto require = [](bool ok, const std::string& key, const char* what) {
    if (!ok) throw config::ConfigError(key + " must be " + what);
  };
  const std::string at = s.path() + ".", cat = c.path() + ".", oat = o.path() + ".";
  require(p.memory_cap_mb >= 0 && p.memory_cap_mb <= 1e6, at + "memory_cap_mb", "in [0, 1e6]");
  require(p.publish_period_s >= 0 && std::isfinite(p.publish_period_s), at + "publish_period_s", ">= 0");
  require(p.queue_keyframes >= 1 && p.queue_keyframes <= 100000, at + "queue_keyframes", "in [1, 100000]");
  require(p.queue_paths >= 1 && p.queue_paths <= 100000, at + "queue_paths", "in [1, 100000]");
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
  require(q.rebuild_threads == 1 || q.rebuild_threads == 2, oat + "rebuild_threads", "1 or 2");
  require(q.rebuild_period_s >= 0 && q.rebuild_period_s <= 3600, oat + "rebuild_period_s", "in [0, 3600] s");
  require(q.block_bits >= 3 && q.block_bits <= 10, oat + "block_bits", "in [3, 10]");
  return p;
}

Mapper::Mapper(const Params& p, fs::path dir, Execution rebuilds)
    : p_(p), dir_(std::move(dir)),
      store_(StoreParams{static_cast<size_t>(p.memory_cap_mb * 1024 * 1024), dir_.empty() ? fs::path() : dir_ / "keyframes"}) {
  if (p_.octomap) {
    const Execution e = p_.octomap_background ? rebuilds : Execution::Inline;
    occupancy_ = std::make_unique<OccupancyMap>(p_.occupancy, store_, e);
  }
}

Eigen::Isometry3d Mapper::mapPose(int64_t id) const {
  if (const auto it = placed_.find(id); it != placed_.end()) return it->second;
  return T_map_odom_ * odom_.at(id);
}

Eigen::Isometry3d Mapper::placeNew(int64_t id, const Eigen::Isometry3d& T_odom_body) const {
  if (const auto it = placed_.find(id); it != placed_.end()) return it->second;
  return T_map_odom_ * T_odom_body;
}

double Mapper::restoreKeyframe(int64_t id, int64_t utime, const Eigen::Isometry3d& T_odom_body,
                               const Eigen::Isometry3d& T_map_body_cast) {
  store_.adopt(id);
  odom_[id] = T_odom_body;
  utime_[id] = utime;
  double ms = 0;
  if (occupancy_) {
    occupancy_->advanceClock(utime);
    ms = occupancy_->insert(id, T_map_body_cast);
  }
  insert_ms_.push_back(ms);
  return ms;
}

double Mapper::addKeyframe(const Keyframe& k) {
  odom_[k.id] = k.T_odom_body;
  utime_[k.id] = k.utime;
  StoredKeyframe s;
  s.id = k.id;
  s.utime = k.utime;
  s.points.reserve(k.cloud.size());
  for (size_t i = 0; i < k.cloud.size(); ++i) {
    const Eigen::Vector3f& c = k.cloud[i];
    s.points.push_back({c.x(), c.y(), c.z(), i < k.intensity.size() ? k.intensity[i] : 0.0f});
  }
  store_.add(std::move(s));
  double ms = 0;
  if (occupancy_) {
    occupancy_->poll();
    occupancy_->advanceClock(k.utime);  // a rebuild held back for its period may start here
    ms = occupancy_->insert(k.id, mapPose(k.id));
  }
  insert_ms_.push_back(ms);
  return ms;
}

void Mapper::setPath(const std::vector<KeyframePose>& path) {
  int64_t newest = -1;
  for (const auto& k : path) {
    placed_[k.id] = k.T_map_body;
    if (odom_.count(k.id) && k.id > newest) newest = k.id;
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

FinishedMap Mapper::finish() {
  FinishedMap out;
  out.poses = poses();
  out.utimes = utime_;
  size_t i = 0;
  for (const auto& [id, T] : odom_) out.insert_ms.emplace_back(id, i < insert_ms_.size() ? insert_ms_[i++] : 0.0);
  if (dir_.empty()) return out;
  if (occupancy_) out.final_rebuild = occupancy_->finalize(out.poses);
  // The rebuild's scratch trees freed millions of small nodes that glibc keeps; the point map's
  // large buffers cannot reuse them. Returned to the system first, they do not add to the peak.
  ::malloc_trim(0);
  store_.persistAll();
  if (p_.point_map && !out.poses.empty()) out.cloud = buildPointMap(store_, out.poses, p_.cloud, &out.cloud_stats);
  return out;
}

}  // namespace gcslam::mapping
