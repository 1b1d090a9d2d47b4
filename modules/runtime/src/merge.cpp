#include "gcslam/runtime/merge.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/graph/joint.hpp"
#include "gcslam/graph/params.hpp"
#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/mapping/map_files.hpp"
#include "gcslam/mapping/mapper.hpp"
#include "gcslam/runtime/session.hpp"
#include "gcslam/scancontext/database.hpp"
#include "gcslam/scancontext/detector.hpp"

namespace fs = std::filesystem;

namespace gcslam::runtime {

namespace {

/// A row of loop_attempts.csv as a merge carries it: its two ids, whether it was accepted, and
/// the text after the ids (source, figures, reason), unchanged.
struct AttemptRow {
  int64_t to_id = 0, from_id = 0;
  bool accepted = false;
  std::string source, rest;
};

/// One finished run folder, as much of it as a merge reads.
struct Run {
  fs::path dir;
  std::string label;  ///< "gcslam merge A DIR": how errors name it
  config::Config config;
  mapping::PoseMap poses;            ///< final T_map_body by id (keyframes/poses.csv)
  std::map<int64_t, int64_t> utimes;  ///< by id
  /// Its own verifications (those onto a map it was localised in, source map_*, left out: their
  /// from_id is that map's keyframe).
  std::vector<AttemptRow> attempts;
  nlohmann::json status;  ///< status.json (null if absent or unreadable)

  int64_t firstUtime() const { return utimes.begin()->second; }
  int64_t lastUtime() const { return utimes.rbegin()->second; }
  std::runtime_error error(const std::string& what) const { return std::runtime_error(label + ": " + what); }
};

std::vector<AttemptRow> readAttempts(const fs::path& path) {
  std::vector<AttemptRow> rows;
  std::ifstream f(path);
  if (!f) return rows;
  std::string line;
  std::getline(f, line);
  const std::string header(scancontext::kAttemptsCsvHeader);
  if (line + "\n" != header)
    throw std::runtime_error(path.string() + ":1: not the header of loop_attempts.csv (" +
                             header.substr(0, header.size() - 1) + ")");
  for (int n = 2; std::getline(f, line); ++n) {
    if (line.empty()) continue;
    // to_id, from_id, source, descriptor_distance, yaw_rad, converged, accepted, ...
    std::vector<std::string> fields;
    std::stringstream ss(line);
    for (std::string v; fields.size() < 7 && std::getline(ss, v, ',');) fields.push_back(v);
    AttemptRow r;
    try {
      if (fields.size() < 7) throw std::invalid_argument("short");
      r.to_id = std::stoll(fields[0]);
      r.from_id = std::stoll(fields[1]);
      r.accepted = std::stoi(fields[6]) != 0;
    } catch (const std::exception&) {
      throw std::runtime_error(path.string() + ":" + std::to_string(n) + ": expected to_id,from_id,source,...,accepted,...");
    }
    r.source = fields[2];
    r.rest = line.substr(fields[0].size() + fields[1].size() + 2);
    if (r.source.rfind("map_", 0) != 0) rows.push_back(std::move(r));
  }
  return rows;
}

Run openRun(const fs::path& dir, const char* name) {
  Run r;
  r.dir = dir;
  r.label = std::string("gcslam merge ") + name + " " + dir.string();
  scancontext::PriorMap::checkFolder(dir, std::string("gcslam merge ") + name);
  const fs::path poses = dir / "keyframes" / "poses.csv", cfg = dir / "config_used.yaml";
  if (!fs::exists(poses)) throw r.error("no keyframes/poses.csv (the mapping module writes it at the end of a run)");
  if (!fs::exists(cfg)) throw r.error("no config_used.yaml (gcslam run writes it)");
  r.config = config::Config::fromFile(cfg);
  r.poses = mapping::readPoses(poses, &r.utimes);
  r.attempts = readAttempts(dir / "loop_attempts.csv");
  for (const AttemptRow& a : r.attempts)
    if (a.accepted && (!r.poses.count(a.to_id) || !r.poses.count(a.from_id)))
      throw r.error("loop_attempts.csv: the loop " + std::to_string(a.from_id) + " -> " + std::to_string(a.to_id) +
                    " names a keyframe keyframes/poses.csv does not have");
  try {
    if (fs::exists(dir / "status.json")) r.status = nlohmann::json::parse(readFile(dir / "status.json"));
  } catch (const std::exception&) {
    r.status = nullptr;  // only the list of sessions is read from it; a run without it is one session
  }
  return r;
}

graph::JointSession jointSessionOf(const Run& r) {
  graph::JointSession s;
  for (const auto& [id, T] : r.poses) s.poses.push_back({id, r.utimes.at(id), T});
  for (const AttemptRow& a : r.attempts)
    if (a.accepted) s.loops.push_back({a.from_id, a.to_id});
  return s;
}

/// The sessions a run folder holds: a merged one lists them in status.json, any other is one.
nlohmann::ordered_json sessionsOf(const Run& r) {
  if (r.status.is_object() && r.status.contains("merge") && r.status["merge"].contains("sessions"))
    return r.status["merge"]["sessions"];
  nlohmann::ordered_json s;
  s["run"] = fs::absolute(r.dir).lexically_normal().string();
  s["keyframes"] = r.poses.size();
  s["first_utime"] = r.firstUtime();
  s["last_utime"] = r.lastUtime();
  return nlohmann::ordered_json::array({s});
}

nlohmann::ordered_json poseJson(const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  const Eigen::Vector3d t = T.translation();
  return {{"position", {t.x(), t.y(), t.z()}}, {"q_wxyz", {q.w(), q.x(), q.y(), q.z()}}};
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// What B's keyframes found in A: where B was placed and the verified matches.
struct Placement {
  scancontext::SessionState state;
  std::vector<MapMatch> matches;
  std::vector<std::pair<int64_t, scancontext::Attempt>> attempts;  ///< (B's keyframe, verification onto A)
};

Placement placeInA(const Run& a, const Run& b, bool progress) {
  scancontext::Params p = scancontext::Params::fromYaml(b.config.section("scancontext"));
  p.map_dir = a.dir.string();
  p.load_path.clear();
  p.save_path.clear();
  scancontext::Detector detector(p);
  const auto store = mapping::KeyframeStore::open(b.dir / "keyframes");
  Placement out;
  size_t done = 0;
  for (const auto& [id, T] : b.poses) {
    if (!store->contains(id)) throw b.error("keyframes/ has no file for keyframe " + std::to_string(id) + " of poses.csv");
    const auto stored = store->get(id);
    Keyframe k;
    k.id = id;
    k.utime = b.utimes.at(id);
    k.T_odom_body = T;
    k.cloud.reserve(stored->points.size());
    k.intensity.reserve(stored->points.size());
    for (const mapping::Point& q : stored->points) {
      k.cloud.emplace_back(q.x, q.y, q.z);
      k.intensity.push_back(q.intensity);
    }
    const scancontext::Result r = detector.addKeyframe(k);
    for (const scancontext::Attempt& at : r.map_attempts) out.attempts.push_back({id, at});
    out.matches.insert(out.matches.end(), r.map_matches.begin(), r.map_matches.end());
    if (progress && r.relocalised_now)
      std::printf("  placed at B's keyframe %lld after %.1f m of its path\n", static_cast<long long>(id),
                  detector.session().path_until_m);
    if (progress && (++done % 50 == 0 || done == b.poses.size()))
      std::printf("  %zu / %zu keyframes of B matched against A: %zu verified matches\n", done, b.poses.size(),
                  out.matches.size());
    std::fflush(stdout);
  }
  out.state = detector.session();
  return out;
}

/// The merged place database: A's own places and B's (ids shifted), each at its merged pose.
void writeDatabase(const Run& a, const Run& b, int64_t offset, const mapping::PoseMap& poses, const fs::path& path) {
  const scancontext::Params p = scancontext::Params::fromYaml(a.config.section("scancontext"));
  scancontext::Database merged(p.descriptor, p.search);
  for (const auto& [run, shift] : {std::pair<const Run*, int64_t>{&a, 0}, {&b, offset}}) {
    scancontext::Database db(p.descriptor, p.search);
    db.load(run->dir / "scancontext.bin");  // its own places are session 1 once loaded
    size_t added = 0;
    for (size_t i = 0; i < db.size(); ++i) {
      scancontext::Entry e = db.entry(i);
      if (e.session != 1) continue;  // places of sessions it had loaded itself (no clouds kept)
      const auto it = poses.find(e.id + shift);
      if (it == poses.end())
        throw run->error("scancontext.bin: place " + std::to_string(e.id) + " has no keyframe in keyframes/poses.csv");
      e.id += shift;
      e.T_map_body = it->second;
      merged.add(std::move(e));
      ++added;
    }
    // C is the prior of a next session, which needs a place for every keyframe it stores.
    if (added != run->poses.size())
      throw run->error("scancontext.bin holds " + std::to_string(added) + " places of the run, keyframes/poses.csv " +
                       std::to_string(run->poses.size()) + " keyframes: not of one run");
  }
  merged.save(path);
}

/// loop_attempts.csv of C: A's rows, B's with its ids shifted, then the verifications between them.
void writeAttempts(const Run& a, const Run& b, int64_t offset, const Placement& placement, const fs::path& path) {
  std::string csv = scancontext::kAttemptsCsvHeader;
  for (const AttemptRow& r : a.attempts) csv += std::to_string(r.to_id) + "," + std::to_string(r.from_id) + "," + r.rest + "\n";
  for (const AttemptRow& r : b.attempts)
    csv += std::to_string(r.to_id + offset) + "," + std::to_string(r.from_id + offset) + "," + r.rest + "\n";
  for (const auto& [b_id, at] : placement.attempts)
    csv += scancontext::attemptCsvRow(b_id + offset, at, (std::string("session_") + scancontext::name(at.source)).c_str());
  writeFileAtomic(path, csv);
}

/// C's files into `tmp` (all but status.json): the keyframe store with B's ids shifted, the
/// merged poses and trajectory, the place database, the loops, A's config, the truths of both,
/// and the maps rebuilt from every keyframe. Returns the maps' sizes.
std::pair<mapping::ReexportReport, mapping::ReexportReport> writeMerged(const Run& a, const Run& b, int64_t offset,
                                                                        const Placement& placed,
                                                                        const graph::JointResult& solved,
                                                                        const fs::path& tmp, bool progress) {
  fs::remove_all(tmp);
  fs::create_directories(tmp / "keyframes");
  mapping::PoseMap poses;
  std::map<int64_t, int64_t> utimes;
  std::vector<StampedPose> trajectory;
  for (const auto& k : solved.a) poses[k.id] = k.T_map_body, utimes[k.id] = k.utime;
  for (const auto& k : solved.b) poses[k.id + offset] = k.T_map_body, utimes[k.id + offset] = k.utime;
  for (const auto& [id, T] : poses) trajectory.push_back({utimes.at(id), T});
  const auto byTime = [](const StampedPose& x, const StampedPose& y) { return x.utime < y.utime; };
  std::sort(trajectory.begin(), trajectory.end(), byTime);
  for (const auto& [id, T] : a.poses)
    fs::copy_file(mapping::KeyframeStore::fileOf(a.dir / "keyframes", id), mapping::KeyframeStore::fileOf(tmp / "keyframes", id));
  for (const auto& [id, T] : b.poses) {
    mapping::StoredKeyframe k = mapping::KeyframeStore::readFile(mapping::KeyframeStore::fileOf(b.dir / "keyframes", id));
    k.id += offset;
    mapping::KeyframeStore::writeFile(mapping::KeyframeStore::fileOf(tmp / "keyframes", k.id), k);
  }
  mapping::writePoses(tmp / "keyframes" / "poses.csv", poses, utimes);
  writeTum(tmp / "trajectory.tum", trajectory);
  writeDatabase(a, b, offset, poses, tmp / "scancontext.bin");
  writeAttempts(a, b, offset, placed, tmp / "loop_attempts.csv");
  fs::copy_file(a.dir / "config_used.yaml", tmp / "config_used.yaml");
  if (fs::exists(a.dir / "gt.tum") && fs::exists(b.dir / "gt.tum")) {
    std::vector<StampedPose> gt = readTum(a.dir / "gt.tum");
    const std::vector<StampedPose> gt_b = readTum(b.dir / "gt.tum");
    gt.insert(gt.end(), gt_b.begin(), gt_b.end());
    std::sort(gt.begin(), gt.end(), byTime);
    writeTum(tmp / "gt.tum", gt);
  }
  const mapping::Params mp = mapping::Params::fromYaml(a.config.section("mapping"));
  if (progress) std::printf("  maps: rebuilding map.pcd and map.bt from %zu keyframes\n", poses.size());
  return {mapping::reexport(tmp, tmp / "map.pcd", mp), mapping::reexport(tmp, tmp / "map.bt", mp)};
}

}  // namespace

nlohmann::ordered_json MergeReport::toJson() const {
  nlohmann::ordered_json j;
  j["keyframes"] = {{"a", a_keyframes}, {"b", b_keyframes}, {"total", a_keyframes + b_keyframes}};
  j["b_id_offset"] = id_offset;
  j["placed_at_b_keyframe"] = placed_at_b_keyframe;
  j["placed_after_m"] = placed_after_m;
  j["T_a_b"] = poseJson(T_a_b);
  j["T_a_b_solved"] = poseJson(T_a_b_solved);
  j["attempts"] = attempts;
  j["matches"] = matches;
  j["solve"] = {{"iterations", iterations},
                {"converged", converged},
                {"a_moved_max_m", moved_a_max_m},
                {"b_moved_max_m", moved_b_max_m},
                {"match_residual_median_before_m", match_median_before_m},
                {"match_residual_median_after_m", match_median_after_m}};
  j["ms"] = ms;
  return j;
}

MergeReport mergeRuns(const fs::path& a_dir, const fs::path& b_dir, const fs::path& out, const MergeOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const Run a = openRun(a_dir, "A"), b = openRun(b_dir, "B");
  if (fs::exists(out) && !(fs::is_directory(out) && fs::is_empty(out)))
    throw std::runtime_error("gcslam merge -o " + out.string() + ": exists and is not an empty folder (nothing is overwritten)");
  checkSamePlatform(a.config, b.dir, "gcslam merge B", a.dir.string() + "/config_used.yaml");
  // One clock, one time line: trajectory.tum and the evaluation pair poses by time.
  if (b.firstUtime() <= a.lastUtime() && a.firstUtime() <= b.lastUtime())
    throw std::runtime_error("gcslam merge: the keyframe times of " + a.dir.string() + " and " + b.dir.string() +
                             " overlap (" + std::to_string(a.firstUtime()) + ".." + std::to_string(a.lastUtime()) +
                             " and " + std::to_string(b.firstUtime()) + ".." + std::to_string(b.lastUtime()) +
                             " us): two sessions of one map are recorded at different times (a simulated session: "
                             "sim:...&day=N)");

  MergeReport rep;
  rep.a_keyframes = a.poses.size();
  rep.b_keyframes = b.poses.size();
  rep.id_offset = a.poses.rbegin()->first + 1;
  if (o.progress)
    std::printf("gcslam merge: placing B (%zu keyframes) in A (%zu keyframes)\n", rep.b_keyframes, rep.a_keyframes);
  const Placement placed = placeInA(a, b, o.progress);
  rep.attempts = placed.attempts.size();
  rep.matches = placed.matches.size();
  if (!placed.state.relocalised)
    throw std::runtime_error("gcslam merge: " + b.dir.string() + " was never placed in " + a.dir.string() + ": " +
                             std::to_string(rep.matches) + " verified matches of " + std::to_string(rep.attempts) +
                             " attempts, not two that agree (the sessions share no place, or too little of one); "
                             "nothing written");
  rep.placed_at_b_keyframe = placed.state.relocalised_keyframe;
  rep.placed_after_m = placed.state.path_until_m;
  rep.T_a_b = placed.state.T_map_session;

  // The joint solve.
  std::vector<graph::JointMatch> matches;
  for (const MapMatch& m : placed.matches) matches.push_back({m.map_keyframe_id, m.keyframe_id, m.T_prior_body, m.covariance});
  const graph::JointParams jp = graph::JointParams::from(graph::Params::fromYaml(a.config.section("graph")));
  const graph::JointResult solved = graph::solveJoint(jointSessionOf(a), jointSessionOf(b), rep.T_a_b, matches, jp);
  rep.moved_a_max_m = solved.moved_a_max_m;
  rep.T_a_b_solved = solved.T_a_b_solved;
  rep.iterations = solved.iterations;
  rep.converged = solved.converged;
  rep.moved_b_max_m = solved.moved_b_max_m;
  rep.match_median_before_m = median(solved.match_before_m);
  rep.match_median_after_m = median(solved.match_after_m);
  if (o.progress)
    std::printf("  joint solve: %zu matches, median residual %.3f -> %.3f m; A moved %.3f m at most, B %.3f m\n",
                matches.size(), rep.match_median_before_m, rep.match_median_after_m, rep.moved_a_max_m,
                rep.moved_b_max_m);

  // C, built beside its place.
  fs::path tmp = out;
  tmp += ".merging";
  const auto [cloud, octo] = writeMerged(a, b, rep.id_offset, placed, solved, tmp, o.progress);

  nlohmann::ordered_json sessions = sessionsOf(a);
  for (const auto& s : sessionsOf(b)) sessions.push_back(s);
  rep.sessions = sessions.size();
  rep.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::ordered_json status;
  status["merge"] = rep.toJson();
  status["merge"]["a"] = fs::absolute(a.dir).lexically_normal().string();
  status["merge"]["b"] = fs::absolute(b.dir).lexically_normal().string();
  status["merge"]["sessions"] = sessions;
  status["merge"]["map"] = {{"points", cloud.points}, {"octomap_leaves", octo.leaves}};
  writeFileAtomic(tmp / "status.json", status.dump(2) + "\n");
  rep.out = out;
  if (fs::exists(out)) fs::remove(out);  // the empty folder checked above
  renameDurably(tmp, out);
  if (o.progress)
    std::printf("gcslam merge: %s holds %zu sessions, %zu keyframes (%zu map points, %zu OctoMap leaves), in %.1f s\n",
                out.c_str(), rep.sessions, rep.a_keyframes + rep.b_keyframes, cloud.points, octo.leaves, rep.ms / 1000);
  return rep;
}

}  // namespace gcslam::runtime
