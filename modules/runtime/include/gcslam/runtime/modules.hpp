#pragma once
// The modules the stack can run, by name. A module lands here when it exists: its node is
// created from the LCM handle and the whole config (it reads its own section).
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/common/node.hpp"
#include "gcslam/runtime/params.hpp"

namespace gcslam::runtime {

struct ModuleInfo {
  std::string name;  ///< config section and `gcslam-<name>` executable
  std::function<std::unique_ptr<Node>(lcm::LCM&, const config::Config&, const Channels&,
                                      const NodeOptions&)>
      create;
};

/// Every module built into this version, in pipeline order.
const std::vector<ModuleInfo>& availableModules();
/// Throws config::ConfigError naming the unknown module and listing the available ones.
const ModuleInfo& findModule(const std::string& name);

/// Top-level config keys every process accepts: modules, channels, runtime and each module.
std::set<std::string> knownTopLevelKeys();

}  // namespace gcslam::runtime
