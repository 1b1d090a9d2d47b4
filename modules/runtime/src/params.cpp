#include "gcslam/runtime/params.hpp"

#include <sstream>

namespace gcslam::runtime {
namespace {
void checkChannel(const std::string& key, const std::string& name, const std::string& source) {
  if (name.empty() || name.find('.') != std::string::npos)
    throw config::ConfigError(source + ": channel '" + key + "' = '" + name +
                              "' must be non-empty and contain no '.' (subscribe takes a regex)");
}
}  // namespace

Channels Channels::fromYaml(const config::Section& s) {
  Channels c;
  const std::pair<const char*, std::string*> all[] = {
      {"lidar", &c.lidar},     {"imu", &c.imu},           {"wheel", &c.wheel},
      {"gps", &c.gps},         {"odometry", &c.odometry}, {"keyframe", &c.keyframe},
      {"gravity", &c.gravity}, {"loop", &c.loop},         {"path", &c.path},
      {"pose", &c.pose},       {"octomap", &c.octomap},   {"status", &c.status}};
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
      .get("status_period_s", p.status_period_s)
      .get("max_input_gap_s", p.max_input_gap_s);
  s.checkNoUnknownKeys();
  if (p.max_input_gap_s <= 0)
    throw config::ConfigError(s.path() + ".max_input_gap_s must be positive");
  return p;
}

std::vector<std::string> modulesOf(const config::Config& cfg) {
  std::vector<std::string> out;
  if (!cfg.has("modules")) return out;
  const auto& n = cfg.root()["modules"].node();
  if (n.isNullNode()) return out;
  if (!n.isSequence())
    throw config::ConfigError(cfg.source() + ": 'modules' must be a list, e.g. [odometry, graph]");
  for (const auto& e : n.asSequence()) {
    if (!e.isScalar()) throw config::ConfigError(cfg.source() + ": 'modules' entries must be names");
    out.push_back(e.as<std::string>());
  }
  return out;
}

std::vector<std::string> splitList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

}  // namespace gcslam::runtime
