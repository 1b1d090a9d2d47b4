#include "gcslam/runtime/session.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/config.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/runtime/merge.hpp"
#include "gcslam/runtime/recorder.hpp"

namespace fs = std::filesystem;

namespace gcslam::runtime {

namespace {

/// The value of a dotted key as text ("" when absent): a scalar, or a list of numbers.
std::string valueOf(const config::Config& c, const std::string& dotted) {
  const auto dot = dotted.find('.');
  config::Section s = c.section(dotted.substr(0, dot));
  std::string rest = dotted.substr(dot + 1);
  for (auto d = rest.find('.'); d != std::string::npos; d = rest.find('.')) {
    if (!s.has(rest.substr(0, d))) return "";
    s = s.sub(rest.substr(0, d));
    rest = rest.substr(d + 1);
  }
  if (!s.has(rest)) return "";
  try {
    std::string v;
    s.get(rest, v);
    return v;
  } catch (const config::ConfigError&) {
    std::vector<double> v;
    s.get(rest, v);
    std::ostringstream ss;
    for (size_t i = 0; i < v.size(); ++i) ss << (i ? ", " : "[") << v[i];
    ss << "]";
    return ss.str();
  }
}

/// A module's last figures by name (empty if it never reported); a figure it did not send is NaN.
std::map<std::string, double> valuesOf(const Recorder& recorder, const std::string& module) {
  std::map<std::string, double> v;
  if (const auto it = recorder.statuses().find(module); it != recorder.statuses().end())
    for (const auto& [name, value] : it->second.values) v[name] = value;
  return v;
}

double figure(const std::map<std::string, double>& v, const std::string& name) {
  const auto it = v.find(name);
  return it == v.end() ? NAN : it->second;
}

}  // namespace

void checkMapPrior(const lcm::StackConfig& sc, const std::vector<std::string>& modules) {
  const std::string& dir = sc.runtime.map;
  if (dir.empty()) return;
  for (const char* needed : {"scancontext", "graph"})
    if (std::find(modules.begin(), modules.end(), needed) == modules.end())
      throw std::runtime_error(std::string("--map needs the ") + needed + " module (" +
                               (std::string(needed) == "graph" ? "it moves the session into the map's frame"
                                                               : "it finds the session's place in the map") +
                               "); it is not in the modules run");
  if (!fs::is_directory(dir)) throw std::runtime_error("--map " + dir + ": no such folder");
  checkSamePlatform(sc.config, dir, "--map", "this run's config");
}

void checkSamePlatform(const config::Config& here, const fs::path& dir, const std::string& what, const std::string& here_name) {
  const fs::path cfg = dir / "config_used.yaml";
  if (!fs::exists(cfg)) throw std::runtime_error(what + " " + dir.string() + ": not a run folder (no config_used.yaml)");
  const config::Config there_cfg = config::Config::fromFile(cfg);
  // What makes the map's clouds and places comparable with this session's: the LiDAR, where it
  // sits, and the descriptor of its places. A key absent on one side takes its default there.
  for (const char* key : {"drivers.velodyne.model", "simulator.lidar.model", "mapping.sensor_origin_m",
                          "scancontext.rings", "scancontext.sectors", "scancontext.max_range_m",
                          "scancontext.sensor_height_m", "scancontext.verify.voxel_m"}) {
    const std::string there = valueOf(there_cfg, key), mine = valueOf(here, key);
    if (there.empty() || mine.empty() || there == mine) continue;
    throw std::runtime_error(what + " " + dir.string() + ": made on another platform: " + key + " is " + there + " in " +
                             cfg.string() + ", " + mine + " in " + here_name);
  }
}

void extendMap(const lcm::RuntimeParams& runtime, const fs::path& out_dir) {
  if (runtime.map.empty() || runtime.map_mode != "extend") return;
  const fs::path status = out_dir / "status.json", extended = out_dir / "extended";
  nlohmann::ordered_json st = fs::exists(status) ? nlohmann::ordered_json::parse(readFile(status)) : nlohmann::ordered_json::object();
  std::string error;
  try {
    fs::remove_all(extended);  // a resumed run that had extended once before its last stop
    const MergeReport r = mergeRuns(runtime.map, out_dir, extended);
    st["session"]["extended"] = r.toJson();
    st["session"]["extended"]["folder"] = fs::absolute(extended).lexically_normal().string();
    st["session"]["extended"]["sessions"] = r.sessions;
  } catch (const std::exception& e) {
    error = e.what();
    st["session"]["extend_error"] = error;
  }
  writeFileAtomic(status, st.dump(2) + "\n");
  if (!error.empty())
    throw std::runtime_error("--map-mode extend: the map was not extended (" + error + "); the session's own outputs in " +
                             out_dir.string() + " are complete");
}

nlohmann::ordered_json sessionJson(const lcm::RuntimeParams& runtime, const Recorder& recorder) {
  if (runtime.map.empty()) return nullptr;
  nlohmann::ordered_json s;
  s["map"] = fs::absolute(runtime.map).lexically_normal().string();
  s["mode"] = runtime.map_mode;
  const auto v = valuesOf(recorder, "scancontext");
  auto get = [&](const std::string& k) { return figure(v, k); };
  const bool relocalised = get("relocalised") == 1.0;
  s["relocalised"] = relocalised;
  s["relocalised_at_utime"] = relocalised ? nlohmann::ordered_json(static_cast<int64_t>(get("relocalised_at_utime"))) : nullptr;
  s["relocalised_keyframe"] = relocalised ? nlohmann::ordered_json(static_cast<int64_t>(get("relocalised_keyframe"))) : nullptr;
  s["relocalised_after_m"] = relocalised ? nlohmann::ordered_json(get("relocalised_after_m")) : nullptr;
  if (relocalised)
    s["T_map_session"] = {{"position", {get("T_map_session_x_m"), get("T_map_session_y_m"), get("T_map_session_z_m")}},
                          {"q_wxyz", {get("T_map_session_qw"), get("T_map_session_qx"), get("T_map_session_qy"),
                                      get("T_map_session_qz")}}};
  else
    s["T_map_session"] = nullptr;
  s["on_map"] = get("on_map") == 1.0;
  for (const char* k : {"left_map", "returned_to_map", "map_attempts", "map_matches", "map_places",
                        "map_keyframes_left_out"})
    if (std::isfinite(get(k))) s[k] = static_cast<int64_t>(get(k));
  s["trajectory_frame"] = relocalised ? "map" : "session";
  return s;
}

std::vector<StampedPose> posesInMapFrame(const lcm::RuntimeParams& runtime, const Recorder& recorder) {
  std::vector<StampedPose> poses = recorder.poses();
  if (runtime.map.empty()) return poses;
  const auto g = valuesOf(recorder, "graph"), s = valuesOf(recorder, "scancontext");
  if (figure(g, "relocalised") != 1.0 || figure(s, "relocalised") != 1.0) return poses;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(figure(s, "T_map_session_x_m"), figure(s, "T_map_session_y_m"), figure(s, "T_map_session_z_m"));
  T.linear() = Eigen::Quaterniond(figure(s, "T_map_session_qw"), figure(s, "T_map_session_qx"),
                                  figure(s, "T_map_session_qy"), figure(s, "T_map_session_qz"))
                   .normalized()
                   .toRotationMatrix();
  const auto applied = static_cast<int64_t>(figure(g, "relocalised_applied_utime"));
  for (auto& p : poses)
    if (p.utime <= applied) p.T = T * p.T;  // the keyframe's own scan was corrected before its update
  return poses;
}

}  // namespace gcslam::runtime
