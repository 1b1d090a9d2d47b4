#pragma once
// The main of every module's executable (`gcslam-<module>`), so that a module's app/main.cpp is
// one call: parse `--config C [--lcm-url URL] [--set key=value]...`, load the stack config,
// build the node, handle LCM until SIGINT or SIGTERM, then let the node finish what it holds
// and publish a last status. Errors in the config or the LCM URL: a message and exit code 1.
#include <lcm/lcm-cpp.hpp>

#include <functional>
#include <memory>
#include <string>

#include "gcslam/lcm/node.hpp"
#include "gcslam/lcm/stack_config.hpp"

namespace gcslam::lcm {

/// Builds a module's node from the LCM handle, the stack config (the node reads its own
/// section) and the node options. The same factory serves `gcslam run` (runtime registry).
using NodeFactory =
    std::function<std::unique_ptr<Node>(::lcm::LCM&, const StackConfig&, const NodeOptions&)>;

int runModuleMain(int argc, char** argv, const std::string& module, const std::string& description,
                  const NodeFactory& factory);

}  // namespace gcslam::lcm
