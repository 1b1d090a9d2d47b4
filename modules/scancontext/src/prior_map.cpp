#include "gcslam/scancontext/prior_map.hpp"

#include <cmath>
#include <fstream>
#include <sstream>
#include <limits>
#include <stdexcept>

#include <mrpt/topography/conversions.h>

#include "gcslam/common/trajectory.hpp"
#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/mapping/map_files.hpp"
#include "gcslam/scancontext/database.hpp"
#include "gcslam/scancontext/verify.hpp"

namespace fs = std::filesystem;

namespace gcslam::scancontext {

namespace {

std::runtime_error notARun(const fs::path& dir, const std::string& what, const std::string& label = "--map") {
  return std::runtime_error(label + " " + dir.string() + ": not a finished run folder: " + what);
}

}  // namespace

void PriorMap::checkFolder(const fs::path& dir, const std::string& what) {
  if (!fs::is_directory(dir)) throw notARun(dir, "no such folder", what);
  if (fs::exists(dir / "checkpoint"))
    throw notARun(dir, "it holds a checkpoint (the run was stopped or killed): finish it with gcslam run --resume " +
                           dir.string() + " first",
                           what);
  for (const char* f : {"scancontext.bin", "trajectory.tum"})
    if (!fs::exists(dir / f)) throw notARun(dir, std::string("no ") + f + " (a run with the scancontext, graph and mapping modules writes it)", what);
  if (!fs::is_directory(dir / "keyframes")) throw notARun(dir, "no keyframes/ (a run with the mapping module writes it)", what);
}

PriorMap::PriorMap(const fs::path& dir, const Database& db, int32_t session, double voxel_m, int cache_keyframes)
    : dir_(dir), voxel_m_(voxel_m), cache_keyframes_(static_cast<size_t>(std::max(cache_keyframes, 1))) {
  checkFolder(dir);
  // The places: the prior run's own keyframes (session 0 in its file, `session` once loaded), not
  // those of sessions it had loaded itself, whose clouds it never kept.
  for (size_t i = 0; i < db.size(); ++i) {
    const Entry& e = db.entry(i);
    if (e.session == session) places_[e.id] = Place{e.utime, e.T_map_body};
  }
  if (places_.empty()) throw notARun(dir, databasePath().string() + " holds no place of that run");
  // The poses are the run's final ones: the database was saved before the graph's last solve,
  // which moves keyframes by decimetres (KITTI: 0.5 m). keyframes/poses.csv holds them by id (the
  // mapping writes it at the end, `gcslam merge` too, where two sessions' times may coincide);
  // a folder without it gives them by keyframe time in trajectory.tum.
  const fs::path by_id = dir / "keyframes" / "poses.csv", traj = dir / "trajectory.tum";
  size_t matched = 0;
  if (fs::exists(by_id)) {
    const mapping::PoseMap final_pose = mapping::readPoses(by_id);
    for (auto& [id, p] : places_)
      if (const auto it = final_pose.find(id); it != final_pose.end()) p.T_map_body = it->second, ++matched;
  } else {
    std::map<int64_t, Eigen::Isometry3d> final_pose;
    for (const StampedPose& p : readTum(traj)) final_pose[p.utime] = p.T;
    for (auto& [id, p] : places_)
      if (const auto it = final_pose.find(p.utime); it != final_pose.end()) p.T_map_body = it->second, ++matched;
  }
  if (matched != places_.size())
    throw std::runtime_error("--map " + dir.string() + ": " + (fs::exists(by_id) ? by_id : traj).string() + " has a pose for " +
                             std::to_string(matched) + " of the " + std::to_string(places_.size()) + " places of " +
                             databasePath().string() + ": the poses and the places are not of one run");

  store_ = mapping::KeyframeStore::open(dir / "keyframes");
  for (const int64_t id : store_->ids())
    if (!places_.count(id))
      throw std::runtime_error("--map " + dir.string() + ": " + mapping::KeyframeStore::fileOf(dir / "keyframes", id).string() +
                               " is keyframe " + std::to_string(id) + ", which " + databasePath().string() +
                               " does not know: the keyframe store and the places are not of one run");
  std::vector<int64_t> missing;
  for (const auto& [id, p] : places_)
    if (!store_->contains(id)) missing.push_back(id);
  for (const int64_t id : missing) leaveOut(id, "no file in keyframes/");
  if (places_.empty()) throw notARun(dir, "no place has a keyframe file");
  // The store's times against the places' (first, middle and last): another run's store with
  // the same ids is refused here.
  std::vector<int64_t> ids;
  for (const auto& [id, p] : places_) ids.push_back(id);
  for (const size_t k : {size_t{0}, ids.size() / 2, ids.size() - 1}) {
    const int64_t id = ids[k];
    try {
      const auto kf = store_->get(id);
      if (kf->utime != places_.at(id).utime)
        throw std::runtime_error("--map " + dir.string() + ": keyframe " + std::to_string(id) + " is at " +
                                 std::to_string(kf->utime) + " us in keyframes/ but at " +
                                 std::to_string(places_.at(id).utime) + " us in " + databasePath().string() +
                                 ": the keyframe store and the places are not of one run");
    } catch (const std::runtime_error& e) {
      if (std::string(e.what()).rfind("--map ", 0) == 0) throw;
      leaveOut(id, e.what());  // a damaged file: used without it
    }
  }
  if (fs::exists(dir / "gps.csv")) readFixes(dir / "gps.csv");
}

void PriorMap::readFixes(const fs::path& gps_csv) {
  // gps.csv (gcslam run's): utime,latitude_deg,longitude_deg,altitude_m,fix_type,sigma_h_m. A
  // file that cannot be read costs the GPS guess only: placement by the places goes on.
  std::ifstream f(gps_csv);
  std::string line;
  if (!std::getline(f, line) || line.rfind("utime,latitude_deg,longitude_deg,altitude_m,fix_type", 0) != 0) return;
  std::map<int64_t, Eigen::Vector3d> fixes;  // by time: latitude, longitude, altitude
  while (std::getline(f, line)) {
    long long utime = 0;
    double lat = 0, lon = 0, alt = 0;
    int fix = 0;
    if (std::sscanf(line.c_str(), "%lld,%lf,%lf,%lf,%d", &utime, &lat, &lon, &alt, &fix) != 5) continue;
    if (fix <= 0 || !std::isfinite(lat + lon + alt)) continue;
    fixes[utime] = Eigen::Vector3d(lat, lon, alt);
  }
  if (fixes.empty()) return;
  enu_origin_ = fixes.begin()->second;
  const mrpt::topography::TGeodeticCoords origin(enu_origin_[0], enu_origin_[1], enu_origin_[2]);
  for (const auto& [id, p] : places_) {
    // The fix nearest in time to the keyframe, within 0.25 s.
    auto it = fixes.lower_bound(p.utime);
    auto best = fixes.end();
    for (auto c : {it, it == fixes.begin() ? fixes.end() : std::prev(it)})
      if (c != fixes.end() && std::llabs(c->first - p.utime) <= 250000 &&
          (best == fixes.end() || std::llabs(c->first - p.utime) < std::llabs(best->first - p.utime)))
        best = c;
    if (best == fixes.end()) continue;
    mrpt::math::TPoint3D enu;
    mrpt::topography::geodeticToENU_WGS84(
        mrpt::topography::TGeodeticCoords(best->second[0], best->second[1], best->second[2]), enu, origin);
    place_enu_.push_back({id, Eigen::Vector3d(enu.x, enu.y, enu.z)});
  }
}

std::optional<int64_t> PriorMap::nearestToFix(const GpsFix& fix, double radius_m) const {
  if (place_enu_.empty()) return std::nullopt;
  mrpt::math::TPoint3D enu;
  mrpt::topography::geodeticToENU_WGS84(
      mrpt::topography::TGeodeticCoords(fix.latitude_deg, fix.longitude_deg, fix.altitude_m), enu,
      mrpt::topography::TGeodeticCoords(enu_origin_[0], enu_origin_[1], enu_origin_[2]));
  std::optional<int64_t> best;
  double best_d = radius_m;
  for (const auto& [id, p] : place_enu_) {
    if (!places_.count(id)) continue;  // left out since
    const double d = std::hypot(p.x() - enu.x, p.y() - enu.y);
    if (d <= best_d) best_d = d, best = id;
  }
  return best;
}

PriorMap::~PriorMap() = default;

void PriorMap::leaveOut(int64_t id, const std::string& why) {
  places_.erase(id);
  left_out_.push_back("keyframe " + std::to_string(id) + ": " + why);
}

std::optional<int64_t> PriorMap::nearest(const Eigen::Vector3d& position, double radius_m) const {
  std::optional<int64_t> best;
  double best_d = radius_m;
  for (const auto& [id, p] : places_) {
    const double d = (p.T_map_body.translation() - position).norm();
    if (d <= best_d) best_d = d, best = id;
  }
  return best;
}

double PriorMap::distanceToNearest(const Eigen::Vector3d& position) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& [id, p] : places_) best = std::min(best, (p.T_map_body.translation() - position).head<2>().norm());
  return best;
}

std::shared_ptr<const std::vector<Eigen::Vector3f>> PriorMap::cloud(int64_t id) {
  for (auto it = cache_.begin(); it != cache_.end(); ++it)
    if (it->first == id) {
      cache_.splice(cache_.begin(), cache_, it);
      return it->second;
    }
  if (!places_.count(id)) return nullptr;
  std::shared_ptr<const mapping::StoredKeyframe> kf;
  try {
    kf = store_->get(id);
  } catch (const std::exception& e) {
    leaveOut(id, e.what());
    return nullptr;
  }
  if (kf->utime != places_.at(id).utime) {
    leaveOut(id, "its file is at another time than its place");
    return nullptr;
  }
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(kf->points.size());
  for (const auto& p : kf->points) pts.emplace_back(p.x, p.y, p.z);
  auto c = std::make_shared<const std::vector<Eigen::Vector3f>>(voxelDownsample(pts, voxel_m_));
  cache_.emplace_front(id, c);
  if (cache_.size() > cache_keyframes_) cache_.pop_back();
  return c;
}

std::vector<Eigen::Vector3f> PriorMap::submap(int64_t centre, int neighbours) {
  std::vector<Eigen::Vector3f> out;
  const auto c = places_.find(centre);
  if (c == places_.end()) return out;
  const Eigen::Isometry3d T_centre_map = c->second.T_map_body.inverse();
  std::vector<int64_t> ids{centre};
  auto it = c;
  for (int n = 0; n < neighbours && it != places_.begin(); ++n) ids.push_back((--it)->first);
  it = std::next(c);
  for (int n = 0; n < neighbours && it != places_.end(); ++n, ++it) ids.push_back(it->first);
  for (const int64_t id : ids) {
    const auto pts = cloud(id);
    if (!pts) {
      if (id == centre) return {};
      continue;
    }
    const Eigen::Isometry3f T = (T_centre_map * places_.at(id).T_map_body).cast<float>();
    for (const auto& p : *pts) out.push_back(T * p);
  }
  return out;
}

}  // namespace gcslam::scancontext
