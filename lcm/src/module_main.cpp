#include "gcslam/lcm/module_main.hpp"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/stop.hpp"

namespace gcslam::lcm {
namespace {
constexpr int kHandleTimeoutMs = 100;  ///< [ms] how often the stop flag is looked at
}  // namespace

int runModuleMain(int argc, char** argv, const std::string& module, const std::string& description,
                  const NodeFactory& factory) {
  CLI::App app{description};
  std::string config, url, out;
  std::vector<std::string> overrides;
  app.add_option("--config", config, "YAML config")->required()->check(CLI::ExistingFile);
  app.add_option("--lcm-url", url, "LCM URL (default: runtime.lcm_url)");
  app.add_option("--set", overrides, "override a config value, key=value (repeatable)");
  app.add_option("--out", out, "folder for the files the module keeps (gcslam launch's run folder)");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  const std::string name = "gcslam-" + module;
  try {
    const StackConfig sc = loadStackConfig(config, overrides);
    log::setLevel(sc.runtime.logLevel());
    if (url.empty()) url = sc.runtime.lcm_url;
    ::lcm::LCM lcm(url);
    if (!lcm.good()) throw std::runtime_error("cannot open LCM " + url);
    NodeOptions options = sc.nodeOptions();
    if (!out.empty()) {
      std::filesystem::create_directories(out);
      options.out_dir = out;
    }
    const std::unique_ptr<Node> node = factory(lcm, sc, options);
    stop::onSignals();  // the first SIGINT or SIGTERM: finish and save; a second: the end at once
    GCSLAM_INFO(module, "running on " << url);
    while (!stop::requested()) lcm.handleTimeout(kHandleTimeoutMs);
    node->finish();
    node->publishStatus();
    GCSLAM_INFO(module, "stopped: " << node->messagesIn() << " messages in, " << node->messagesOut() << " out, "
                                    << node->drops() << " dropped, " << node->errors() << " errors");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", name.c_str(), e.what());
    return 1;
  }
}

}  // namespace gcslam::lcm
