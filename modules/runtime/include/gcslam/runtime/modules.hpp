#pragma once
// The modules `gcslam run` can carry in one process, by name. A module lands here when it
// exists: its node factory (the same one its own executable's main uses) under the name of its
// config section.
#include <functional>
#include <string>
#include <vector>

#include "gcslam/lcm/module_main.hpp"

namespace gcslam::runtime {

struct ModuleInfo {
  std::string name;     ///< config section and `gcslam-<name>` executable
  lcm::NodeFactory create;
  /// The channels it publishes (besides its status): an LCM log replays these when the module
  /// does not run, so that a recorded front-end feeds a back-end run.
  std::function<std::vector<std::string>(const lcm::Channels&)> publishes;
  /// No other module hears what it publishes: gcslam run may run it on a thread of its own
  /// (module_thread.hpp), and its outputs are the same.
  bool leaf = false;
  /// Its work may fall behind the input for a while without holding up the pose (the mapping, loop
  /// verification): under gcslam launch it runs at runtime.backend_nice, so that when the two
  /// cores do not suffice the kernel gives them to the odometry and the graph first.
  bool deferrable = false;
};

/// Every module built into this version, in pipeline order (the same names as lcm::stackModules()).
const std::vector<ModuleInfo>& availableModules();
/// Throws config::ConfigError naming the unknown module and listing the available ones.
const ModuleInfo& findModule(const std::string& name);

}  // namespace gcslam::runtime
