#include "gcslam/runtime/modules.hpp"

#include "gcslam/graph/node.hpp"
#include "gcslam/gravity/node.hpp"
#include "gcslam/mapping/node.hpp"
#include "gcslam/odometry/node.hpp"
#include "gcslam/scancontext/node.hpp"

namespace gcslam::runtime {

const std::vector<ModuleInfo>& availableModules() {
  // In pipeline order.
  static const std::vector<ModuleInfo> modules = {
      {"odometry", &odometry::makeNode, [](const lcm::Channels& c) { return std::vector{c.odometry, c.keyframe}; }},
      {"gravity", &gravity::makeNode, [](const lcm::Channels& c) { return std::vector{c.gravity}; }},
      {"scancontext", &scancontext::makeNode, [](const lcm::Channels& c) { return std::vector{c.loop}; },
       /*leaf=*/false, /*deferrable=*/true},
      {"graph", &graph::makeNode, [](const lcm::Channels& c) { return std::vector{c.path, c.pose}; }},
      {"mapping", &mapping::makeNode, [](const lcm::Channels& c) { return std::vector{c.octomap}; }, /*leaf=*/true,
       /*deferrable=*/true},
  };
  return modules;
}

const ModuleInfo& findModule(const std::string& name) {
  for (const auto& m : availableModules())
    if (m.name == name) return m;
  std::string list;
  for (const auto& m : availableModules()) list += (list.empty() ? "" : ", ") + m.name;
  throw config::ConfigError("module '" + name + "' is not part of this build (available: " +
                            (list.empty() ? std::string("none yet") : list) + ")");
}

}  // namespace gcslam::runtime
