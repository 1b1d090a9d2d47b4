#include "gcslam/view/run_loader.hpp"

#include <algorithm>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/mapping/map_files.hpp"
#include "gcslam/mapping/mapper.hpp"
#include "gcslam/mapping/point_map.hpp"

namespace gcslam::view {
namespace fs = std::filesystem;
namespace {

constexpr size_t kMapPiece = 65536;  ///< points per chunk of a map.pcd

/// Rows of a CSV with a header line, as name -> text; errors name the file and the line.
std::vector<std::map<std::string, std::string>> readCsv(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  std::string line;
  std::vector<std::string> names;
  std::vector<std::map<std::string, std::string>> rows;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    if (names.empty()) {
      names = cells;
      continue;
    }
    if (cells.size() < names.size())
      throw std::runtime_error(path.string() + ":" + std::to_string(n) + ": " + std::to_string(cells.size()) +
                               " columns, the header has " + std::to_string(names.size()));
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < names.size(); ++i) row[names[i]] = cells[i];
    rows.push_back(std::move(row));
  }
  return rows;
}

double number(const std::map<std::string, std::string>& row, const std::string& key, const fs::path& file) {
  const auto it = row.find(key);
  if (it == row.end()) throw std::runtime_error(file.string() + ": no column " + key);
  try {
    size_t used = 0;
    const double v = std::stod(it->second, &used);
    if (used != it->second.size()) throw std::invalid_argument("trailing text");
    return v;
  } catch (const std::exception&) {
    throw std::runtime_error(file.string() + ": column " + key + ": '" + it->second + "' is not a number");
  }
}

/// A stored keyframe's cloud as the page's points (body frame).
std::vector<PointXYZI> pointsOf(const mapping::StoredKeyframe& kf) {
  std::vector<PointXYZI> pts;
  pts.reserve(kf.points.size());
  for (const auto& p : kf.points) pts.push_back(PointXYZI{p.x, p.y, p.z, p.intensity});
  return pts;
}

/// status.json, parsed (null when absent); an unreadable one is an error naming it.
nlohmann::json readStatus(const fs::path& dir) {
  const fs::path f = dir / "status.json";
  if (!fs::exists(f)) return nullptr;
  try {
    return nlohmann::json::parse(readFile(f));
  } catch (const std::exception& e) {
    throw std::runtime_error(f.string() + ": " + e.what());
  }
}

/// A merged folder's earlier sessions (every one but the last of status.json's merge.sessions),
/// as time spans: their keyframes are drawn as an earlier session's.
std::vector<std::pair<int64_t, int64_t>> earlierSessions(const nlohmann::json& status) {
  std::vector<std::pair<int64_t, int64_t>> spans;
  if (!status.is_object() || !status.contains("merge") || !status["merge"].contains("sessions")) return spans;
  const auto& list = status["merge"]["sessions"];
  for (size_t i = 0; i + 1 < list.size(); ++i)
    spans.emplace_back(list[i].value("first_utime", int64_t(0)), list[i].value("last_utime", int64_t(0)));
  return spans;
}

void loadMap(const fs::path& dir, Assembler& assembler, Scene& scene, RunSummary& s,
             const std::function<void(size_t, size_t)>& progress, std::map<int64_t, int64_t>& keyframe_utimes,
             const std::vector<std::pair<int64_t, int64_t>>& earlier) {
  const fs::path store_dir = dir / "keyframes";
  if (fs::exists(store_dir / "poses.csv")) {
    const auto store = mapping::KeyframeStore::open(store_dir);
    const auto poses = mapping::readPoses(store_dir / "poses.csv");
    std::vector<KeyframePose> path;
    const auto ids = store->ids();
    for (size_t i = 0; i < ids.size(); ++i) {
      const auto kf = store->get(ids[i]);
      const auto pose = poses.find(ids[i]);
      if (pose == poses.end()) continue;  // stored but never placed: not in the map either
      std::vector<PointXYZI> pts = pointsOf(*kf);
      s.map_points += pts.size();
      const bool is_earlier = std::any_of(earlier.begin(), earlier.end(), [&](const auto& span) {
        return kf->utime >= span.first && kf->utime <= span.second;
      });
      scene.addChunk(ChunkData{kf->id, kf->utime, pose->second, std::move(pts), uint8_t(is_earlier ? 1 : 0)});
      path.push_back(KeyframePose{kf->id, kf->utime, pose->second});
      keyframe_utimes[kf->id] = kf->utime;
      if (progress) progress(i + 1, ids.size());
    }
    s.keyframes = path.size();
    assembler.path(std::move(path));
    s.files.push_back("keyframes/");
    return;
  }
  if (fs::exists(dir / "map.pcd")) {
    const auto cloud = mapping::readCloud(dir / "map.pcd");
    for (size_t first = 0, piece = 0; first < cloud.size(); first += kMapPiece, ++piece) {
      ChunkData c;
      c.id = -1 - int64_t(piece);  // never a keyframe id
      for (size_t i = first; i < std::min(cloud.size(), first + kMapPiece); ++i)
        c.points.push_back(PointXYZI{cloud[i].x, cloud[i].y, cloud[i].z, cloud[i].intensity});
      scene.addChunk(std::move(c));
    }
    s.map_points = cloud.size();
    s.files.push_back("map.pcd");
  }
}

}  // namespace

size_t loadPriorMap(const fs::path& map_dir, Scene& scene) {
  const fs::path store_dir = map_dir / "keyframes";
  if (!fs::exists(store_dir / "poses.csv"))
    throw std::runtime_error(map_dir.string() + ": no keyframes/poses.csv (the saved map's keyframes)");
  const auto store = mapping::KeyframeStore::open(store_dir);
  const auto poses = mapping::readPoses(store_dir / "poses.csv");
  size_t n = 0;
  for (const auto& [id, T] : poses) {
    if (!store->contains(id)) continue;
    const auto kf = store->get(id);
    scene.addChunk(ChunkData{kPriorChunkIds - id, kf->utime, T, pointsOf(*kf), 1});
    ++n;
  }
  return n;
}

nlohmann::json runInfo(const fs::path& dir, const RunSummary& r, const Scene& scene) {
  nlohmann::json j = {{"mode", "run"},           {"source", dir.string()},          {"complete", true},
                      {"first_utime", r.first_utime}, {"last_utime", r.last_utime}, {"chunks", scene.stats().chunks},
                      {"keyframes", r.keyframes}};
  if (!r.prior_map.empty()) j["map"] = {{"dir", r.prior_map}, {"keyframes", r.prior_keyframes}};
  if (r.sessions > 1) j["sessions"] = r.sessions;
  return j;
}

std::vector<ModuleStatus> statusesFromJson(const nlohmann::json& status_json) {
  std::vector<ModuleStatus> out;
  if (!status_json.contains("modules") || !status_json["modules"].is_object()) return out;
  for (const auto& [name, m] : status_json["modules"].items()) {
    ModuleStatus s;
    s.module = name;
    s.messages_in = m.value("messages_in", int64_t(0));
    s.messages_out = m.value("messages_out", int64_t(0));
    s.drops = m.value("drops", int64_t(0));
    s.errors = m.value("errors", int64_t(0));
    const int health = m.value("health", 0);
    s.health = health >= 0 && health <= 2 ? static_cast<ModuleHealth>(health) : ModuleHealth::Error;
    s.message = m.value("last_message", std::string());
    if (m.contains("values") && m["values"].is_object())
      for (const auto& [k, v] : m["values"].items())
        s.values.emplace_back(k, v.is_number() ? v.get<double>() : std::numeric_limits<double>::quiet_NaN());
    out.push_back(std::move(s));
  }
  return out;
}

namespace {

/// One run folder being read: each file its own step, the summary and time span kept here.
struct RunReader {
  RunReader(const fs::path& d, Assembler& a, Scene& sc) : dir(d), assembler(a), scene(sc) {}
  const fs::path& dir;
  Assembler& assembler;
  Scene& scene;
  RunSummary s;
  std::map<int64_t, int64_t> keyframe_utimes;
  int64_t t0 = INT64_MAX, t1 = INT64_MIN;

  void span(int64_t t) {
    t0 = std::min(t0, t);
    t1 = std::max(t1, t);
  }
  /// odometry.tum and pose.tum (first: the GPS fixes are aligned to the corrected poses).
  void trajectories() {
    for (const char* name : {"odometry.tum", "pose.tum"}) {
      if (!fs::exists(dir / name)) continue;
      const bool odometry = name[0] == 'o';
      for (const auto& p : readTum(dir / name)) {
        if (odometry) assembler.odometry(p); else assembler.pose(p);
        span(p.utime);
        ++(odometry ? s.odometry : s.poses);
      }
      s.files.push_back(name);
    }
  }
  /// Without a keyframe store the final trajectory is the path (and the poses, if none).
  void pathFromTrajectory() {
    if (s.keyframes > 0 || !fs::exists(dir / "trajectory.tum")) return;
    std::vector<KeyframePose> path;
    const auto traj = readTum(dir / "trajectory.tum");
    for (size_t i = 0; i < traj.size(); ++i) {
      path.push_back(KeyframePose{int64_t(i), traj[i].utime, traj[i].T});
      keyframe_utimes[int64_t(i)] = traj[i].utime;
    }
    if (s.poses == 0)
      for (const auto& p : traj) assembler.pose(p);
    s.keyframes = path.size();
    assembler.path(std::move(path));
    s.files.push_back("trajectory.tum");
  }
  /// The accepted loops of loop_attempts.csv, at their newer keyframe's time.
  void loops() {
    const fs::path f = dir / "loop_attempts.csv";
    if (!fs::exists(f)) return;
    for (const auto& row : readCsv(f)) {
      if (number(row, "accepted", f) == 0) continue;
      // A session's matches onto a saved map (`--map`): from_id is the map's keyframe, not one of
      // this run's; not a loop of this trajectory.
      if (const auto src = row.find("source"); src != row.end() && src->second.rfind("map_", 0) == 0) continue;
      const auto to = int64_t(number(row, "to_id", f));
      const auto t = keyframe_utimes.find(to);
      assembler.loop(LoopEdge{int64_t(number(row, "from_id", f)), to, t == keyframe_utimes.end() ? 0 : t->second});
      ++s.loops;
    }
    s.files.push_back("loop_attempts.csv");
  }
  void gps() {
    const fs::path f = dir / "gps.csv";
    if (!fs::exists(f)) return;
    for (const auto& row : readCsv(f)) {
      GpsFix g;
      g.utime = int64_t(number(row, "utime", f));
      g.fix_type = static_cast<FixType>(int(number(row, "fix_type", f)));
      g.latitude_deg = number(row, "latitude_deg", f);
      g.longitude_deg = number(row, "longitude_deg", f);
      g.altitude_m = number(row, "altitude_m", f);
      const double sh = number(row, "sigma_h_m", f);
      g.cov_enu = Eigen::Vector3d(sh * sh, sh * sh, 4 * sh * sh).asDiagonal();
      assembler.gps(g);
      span(g.utime);
      ++s.gps;
    }
    assembler.fitGpsNow();
    s.files.push_back("gps.csv");
  }
  void statuses(const nlohmann::json& j) {
    if (j.is_null()) return;
    for (auto& m : statusesFromJson(j)) {
      assembler.status(std::move(m));
      ++s.modules;
    }
    s.files.push_back("status.json");
  }
};

}  // namespace

RunSummary loadRun(const fs::path& dir, Assembler& assembler, Scene& scene,
                   const std::function<void(size_t, size_t)>& progress) {
  if (!fs::is_directory(dir)) throw std::runtime_error(dir.string() + ": not a folder (--run wants a run's output folder)");
  RunReader r(dir, assembler, scene);
  const nlohmann::json status = readStatus(dir);
  r.trajectories();
  const auto earlier = earlierSessions(status);
  if (!earlier.empty()) r.s.sessions = earlier.size() + 1;
  loadMap(dir, assembler, scene, r.s, progress, r.keyframe_utimes, earlier);
  // A session of `--map DIR`: DIR's keyframes, drawn as the saved map's. Gone or moved since,
  // the run is still shown, without them (and said).
  if (status.is_object() && status.contains("session") && status["session"].is_object() &&
      status["session"].value("map", std::string()) != "") {
    const fs::path map = status["session"]["map"].get<std::string>();
    try {
      r.s.prior_keyframes = loadPriorMap(map, scene);
      r.s.prior_map = map.string();
      r.s.files.push_back(map.string() + "/keyframes/ (the saved map)");
    } catch (const std::exception& e) {
      GCSLAM_WARN("view", "the saved map of this session is not shown: " << e.what());
    }
  }
  r.pathFromTrajectory();
  r.loops();
  r.gps();
  r.statuses(status);
  const RunSummary& s = r.s;
  if (s.keyframes == 0 && s.map_points == 0 && s.odometry == 0 && s.poses == 0)
    throw std::runtime_error(dir.string() + ": no trajectory (trajectory.tum, pose.tum, odometry.tum) and no map "
                             "(keyframes/, map.pcd): not a run's output folder");
  for (const auto& [id, t] : r.keyframe_utimes) r.span(t);
  if (r.t0 <= r.t1) {
    r.s.first_utime = r.t0;
    r.s.last_utime = r.t1;
  }
  return r.s;
}

}  // namespace gcslam::view
