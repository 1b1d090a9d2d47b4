#include "gcslam/lcm/stack_config.hpp"

#include "gcslam/common/se3.hpp"

#include <algorithm>
#include <sstream>

#include "gcslam/lcm/stack_modules.hpp"

namespace gcslam::lcm {
namespace {

void checkChannel(const std::string& key, const std::string& name, const std::string& where) {
  if (name.empty() || name.find('.') != std::string::npos)
    throw config::ConfigError(where + ": channel '" + key + "' = '" + name +
                              "' must be non-empty and contain no '.' (subscribe takes a regex)");
}

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s.empty() ? std::string("none") : s;
}

/// The `modules:` list of a config (empty if absent); each must be a module of this build.
std::vector<std::string> moduleList(const config::Config& cfg) {
  std::vector<std::string> out;
  if (!cfg.has("modules")) return out;
  const auto& n = cfg.root()["modules"].node();
  if (n.isNullNode()) return out;
  if (!n.isSequence())
    throw config::ConfigError(cfg.source() + ": 'modules' must be a list, e.g. [odometry, graph]");
  for (const auto& e : n.asSequence()) {
    if (!e.isScalar()) throw config::ConfigError(cfg.source() + ": 'modules' entries must be names");
    out.push_back(e.as<std::string>());
    const auto& built = stackModules();
    if (std::find(built.begin(), built.end(), out.back()) == built.end())
      throw config::ConfigError(cfg.source() + ": module '" + out.back() +
                                "' is not part of this build (available: " + joined(built) + ")");
  }
  return out;
}

}  // namespace

Channels Channels::fromYaml(const config::Section& s) {
  Channels c;
  const std::pair<const char*, std::string*> all[] = {
      {"lidar", &c.lidar},     {"imu", &c.imu},           {"wheel", &c.wheel},
      {"gps", &c.gps},         {"odometry", &c.odometry}, {"keyframe", &c.keyframe},
      {"gravity", &c.gravity}, {"loop", &c.loop},         {"path", &c.path},
      {"pose", &c.pose},       {"octomap", &c.octomap},   {"status", &c.status},
      {"map_match", &c.map_match}};
  for (const auto& [key, value] : all) {
    s.get(key, *value);
    checkChannel(key, *value, s.path());
  }
  s.checkNoUnknownKeys();
  return c;
}

RuntimeParams RuntimeParams::fromYaml(const config::Section& s) {
  RuntimeParams p;
  s.get("lcm_url", p.lcm_url)
      .get("log_level", p.log_level)
      .get("status_period_s", p.status_period_s, config::Range::positive(3600))
      .get("max_input_gap_s", p.max_input_gap_s, config::Range::positive(3600))
      .get("max_record_mb", p.max_record_mb, {1, 65536})
      .get("map", p.map)
      .get("map_mode", p.map_mode)
      .get("input_start_s", p.input_start_s, {0, 1e7})
      .get("input_duration_s", p.input_duration_s, {0, 1e7})
      .get("module_threads", p.module_threads)
      .get("backend_nice", p.backend_nice, {0, 19})
      .get("bag_lidar", p.bag_lidar)
      .get("bag_imu", p.bag_imu)
      .get("bag_gps", p.bag_gps)
      .get("bag_odom", p.bag_odom)
      .get("bag_T_body_lidar", p.bag_T_body_lidar);
  s.checkNoUnknownKeys();
  if (p.map_mode != "localise" && p.map_mode != "extend")
    throw config::ConfigError(s.path() + ".map_mode must be localise or extend, not '" + p.map_mode + "'");
  if (!p.bag_T_body_lidar.empty()) {
    try {
      parseExtrinsic(p.bag_T_body_lidar, s.path() + ".bag_T_body_lidar");
    } catch (const std::invalid_argument& e) {
      throw config::ConfigError(e.what());
    }
  }
  try {
    p.logLevel();
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError(s.path() + ".log_level: " + e.what());
  }
  return p;
}

StackConfig loadStackConfig(const std::filesystem::path& file,
                            const std::vector<std::string>& overrides) {
  StackConfig sc;
  if (!file.empty()) sc.config = config::Config::fromFile(file);
  for (const auto& kv : overrides) sc.config.applyOverride(kv);
  sc.config.checkTopLevelKeys(stackSections());
  sc.channels = Channels::fromYaml(sc.config.section("channels"));
  sc.runtime = RuntimeParams::fromYaml(sc.config.section("runtime"));
  sc.modules = moduleList(sc.config);
  return sc;
}

const std::vector<std::string>& stackModules() { return generated::kStackModules; }

std::set<std::string> stackSections() {
  std::set<std::string> keys = {"modules", "channels", "runtime", "simulator", "drivers"};
  keys.insert(stackModules().begin(), stackModules().end());
  return keys;
}

std::vector<std::string> splitList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::filesystem::path checkpointDir(const std::filesystem::path& run_dir) { return run_dir / "checkpoint"; }

CheckpointOptions checkpointOptions(const StackConfig& sc, const std::string& module, const std::filesystem::path& run_dir,
                                    const std::string& session, CheckpointOptions::Trigger trigger) {
  CheckpointOptions o;
  o.dir = checkpointDir(run_dir);
  o.session = session;
  o.config_hash = checkpoint::hashText(sc.config.sectionYaml(module));
  o.trigger = trigger;
  return o;
}

}  // namespace gcslam::lcm
