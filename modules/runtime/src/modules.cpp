#include "gcslam/runtime/modules.hpp"

#include "gcslam/gravity/node.hpp"
#include "gcslam/odometry/node.hpp"

namespace gcslam::runtime {

const std::vector<ModuleInfo>& availableModules() {
  // In pipeline order; scancontext, gravity and graph join as they land.
  static const std::vector<ModuleInfo> modules = {
      {"odometry", &odometry::makeNode},
      {"gravity", &gravity::makeNode},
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
