#include "gcslam/view/scene.hpp"

#include <algorithm>
#include <cmath>

namespace gcslam::view {
namespace {

/// Every `stride`-th point. The clouds arrive voxel-filtered or in firing order, so a stride
/// keeps their spread.
std::vector<PointXYZI> thin(const std::vector<PointXYZI>& pts, size_t stride) {
  if (stride <= 1) return pts;
  std::vector<PointXYZI> out;
  out.reserve(pts.size() / stride + 1);
  for (size_t i = 0; i < pts.size(); i += stride) out.push_back(pts[i]);
  return out;
}

nlohmann::json toJson(const ModuleStatus& s, double rate_in_hz) {
  nlohmann::json values = nlohmann::json::object();
  for (const auto& [k, v] : s.values) values[k] = std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  nlohmann::json j = {{"module", s.module}, {"utime", s.utime}, {"messages_in", s.messages_in},
                      {"messages_out", s.messages_out}, {"drops", s.drops}, {"errors", s.errors},
                      {"latency_p50_ms", s.latency_p50_ms}, {"latency_p99_ms", s.latency_p99_ms},
                      {"latency_max_ms", s.latency_max_ms}, {"health", static_cast<int>(s.health)},
                      {"message", s.message}, {"values", values}};
  if (rate_in_hz >= 0) j["rate_in_hz"] = rate_in_hz;
  return j;
}

}  // namespace

Scene::Scene(SceneParams p) : p_(p) {
  if (p_.point_budget == 0) p_.point_budget = 1;
}

void Scene::changed() {
  ++version_;
  cv_.notify_all();
}

template <class T>
void Scene::append(Series<T>& s, const T& item, size_t cap) {
  s.items.push_back(item);
  if (s.items.size() > std::max<size_t>(cap, 2)) {
    std::vector<T> kept;
    kept.reserve(s.items.size() / 2 + 1);
    for (size_t i = 0; i < s.items.size(); i += 2) kept.push_back(s.items[i]);
    if (kept.back().utime != s.items.back().utime) kept.push_back(s.items.back());
    s.items = std::move(kept);
    ++s.epoch;
  }
  changed();
  s.version = version_;
}

void Scene::rethinAll() {
  stride_ *= 2;
  map_points_ = 0;
  for (auto& [id, c] : chunks_) {
    auto d = std::make_shared<ChunkData>(*c.data);
    d->points = thin(d->points, 2);
    map_points_ += d->points.size();
    c.data = std::move(d);
    c.version = version_;
  }
}

void Scene::addChunk(ChunkData c) {
  std::lock_guard<std::mutex> lock(mutex_);
  map_points_received_ += c.points.size();
  c.points = thin(c.points, stride_);
  changed();
  auto& slot = chunks_[c.id];
  if (slot.data) map_points_ -= slot.data->points.size();
  map_points_ += c.points.size();
  slot.data = std::make_shared<const ChunkData>(std::move(c));
  slot.version = version_;
  while (map_points_ > p_.point_budget && map_points_ > chunks_.size()) rethinAll();
}

void Scene::setKeyframes(std::vector<KeyframePose> k) {
  std::lock_guard<std::mutex> lock(mutex_);
  keyframes_ = std::move(k);
  changed();
  keyframes_version_ = version_;
}

void Scene::addTrajectoryPoint(TrajectoryKind which, int64_t utime, const Eigen::Vector3d& p) {
  std::lock_guard<std::mutex> lock(mutex_);
  append(which == TrajectoryKind::Odometry ? odometry_ : poses_, TrajectoryPoint{utime, p}, p_.trajectory_points);
}

void Scene::setScan(ScanData s) {
  std::lock_guard<std::mutex> lock(mutex_);
  const size_t stride = (s.points.size() + p_.scan_points - 1) / std::max<size_t>(p_.scan_points, 1);
  s.points = thin(s.points, stride);
  scan_ = std::make_shared<const ScanData>(std::move(s));
  ++scans_;
  changed();
  scan_version_ = version_;
}

void Scene::addLoop(const LoopEdge& l) {
  std::lock_guard<std::mutex> lock(mutex_);
  loops_.push_back(l);
  changed();
  loops_version_ = version_;
}

void Scene::addGps(const GpsPoint& g) {
  std::lock_guard<std::mutex> lock(mutex_);
  append(gps_, g, p_.gps_points);
}

void Scene::setGpsAlignment(const GpsAlignment& a) {
  std::lock_guard<std::mutex> lock(mutex_);
  gps_alignment_ = a;
  changed();
  gps_.version = version_;
}

void Scene::setStatus(ModuleStatus s) {
  std::lock_guard<std::mutex> lock(mutex_);
  double rate = -1;
  if (auto it = statuses_.find(s.module); it != statuses_.end()) {
    const ModuleStatus& prev = it->second.status;
    if (s.utime > prev.utime && prev.utime > 0 && s.messages_in >= prev.messages_in)
      rate = double(s.messages_in - prev.messages_in) / (double(s.utime - prev.utime) * 1e-6);
    else
      rate = it->second.rate_in_hz;
  }
  const std::string module = s.module;
  statuses_[module] = StatusShown{std::move(s), rate};
  changed();
  status_version_ = version_;
}

void Scene::setInfo(nlohmann::json info) {
  std::lock_guard<std::mutex> lock(mutex_);
  info_ = std::move(info);
  changed();
  info_version_ = version_;
}

void Scene::setViewerValues(std::vector<std::pair<std::string, double>> values) {
  std::lock_guard<std::mutex> lock(mutex_);
  viewer_values_ = std::move(values);
  changed();
  status_version_ = version_;
}

nlohmann::json Scene::statusJson() const {
  nlohmann::json modules = nlohmann::json::array();
  for (const auto& [name, s] : statuses_) modules.push_back(toJson(s.status, s.rate_in_hz));
  nlohmann::json viewer = nlohmann::json::object();
  for (const auto& [k, v] : viewer_values_) viewer[k] = v;
  viewer["map_points"] = map_points_;
  viewer["map_stride"] = stride_;
  viewer["point_budget"] = p_.point_budget;
  return {{"type", "status"}, {"modules", modules}, {"view", viewer}};
}

std::vector<Frame> Scene::collect(ClientSync& sync, size_t max_bytes) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<Frame> out;
  size_t bytes = 0;
  auto add = [&](Frame f) {
    bytes += f.bytes.size();
    out.push_back(std::move(f));
  };
  if (sync.info < info_version_) {
    nlohmann::json j = info_;
    j["type"] = "info";
    j["point_budget"] = p_.point_budget;
    add(Frame{j.dump(), true});
    sync.info = info_version_;
  }
  if (sync.status < status_version_) {
    add(Frame{statusJson().dump(), true});
    sync.status = status_version_;
  }
  if (sync.keyframes < keyframes_version_) {
    add(encodeKeyframes(keyframes_));
    sync.keyframes = keyframes_version_;
  }
  if (sync.loops < loops_version_) {
    add(encodeLoops(loops_));
    sync.loops = loops_version_;
  }
  auto series = [&](TrajectoryKind which, const Series<TrajectoryPoint>& s, uint64_t& epoch, size_t& sent) {
    const bool reset = epoch != s.epoch;  // new page, or the series was thinned
    if (reset) sent = 0;
    if ((reset && !s.items.empty()) || sent < s.items.size()) {
      add(encodeTrajectory(which, static_cast<uint32_t>(sent), s.items.data() + sent, s.items.size() - sent));
      sent = s.items.size();
    }
    epoch = s.epoch;
  };
  series(TrajectoryKind::Odometry, odometry_, sync.odometry_epoch, sync.odometry_sent);
  series(TrajectoryKind::Pose, poses_, sync.pose_epoch, sync.pose_sent);
  if (sync.gps_epoch != gps_.epoch) sync.gps_sent = 0;
  if (sync.gps < gps_.version) {
    add(encodeGps(static_cast<uint32_t>(sync.gps_sent), gps_alignment_, gps_.items.data() + sync.gps_sent,
                  gps_.items.size() - sync.gps_sent));
    sync.gps_sent = gps_.items.size();
    sync.gps = gps_.version;
  }
  sync.gps_epoch = gps_.epoch;
  if (scan_ && sync.scan < scans_) {
    if (sync.scan > 0) sync.scans_skipped += scans_ - sync.scan - 1;
    add(encodeScan(*scan_));
    sync.scan = scans_;
  }
  for (const auto& [id, c] : chunks_) {
    auto it = sync.chunks.find(id);
    if (it != sync.chunks.end() && it->second >= c.version) continue;
    if (bytes > 0 && bytes + 88 + c.data->points.size() * 16 > max_bytes) break;
    add(encodeChunk(*c.data));
    sync.chunks[id] = c.version;
  }
  return out;
}

std::vector<Frame> Scene::snapshot() const {
  ClientSync sync;
  return collect(sync, SIZE_MAX);
}

uint64_t Scene::version() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return version_;
}

uint64_t Scene::waitForChange(uint64_t seen, std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait_for(lock, timeout, [&] { return version_ != seen; });
  return version_;
}

SceneStats Scene::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  SceneStats s;
  s.chunks = chunks_.size();
  s.map_points = map_points_;
  s.map_points_received = map_points_received_;
  s.stride = stride_;
  s.keyframes = keyframes_.size();
  s.odometry = odometry_.items.size();
  s.poses = poses_.items.size();
  s.loops = loops_.size();
  s.gps = gps_.items.size();
  s.scans = scans_;
  return s;
}

}  // namespace gcslam::view
