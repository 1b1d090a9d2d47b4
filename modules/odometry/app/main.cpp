// gcslam-odometry: the LIO front-end as its own process.
#include <CLI/CLI.hpp>
#include <csignal>

#include "gcslam/odometry/node.hpp"
#include "gcslam/runtime/modules.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
}

int main(int argc, char** argv) {
  CLI::App app{"GC-SLAM LiDAR-inertial odometry"};
  std::string config, url;
  std::vector<std::string> sets;
  app.add_option("--config", config, "YAML config")->required()->check(CLI::ExistingFile);
  app.add_option("--lcm-url", url, "LCM URL (default: runtime.lcm_url)");
  app.add_option("--set", sets, "override a config value, key=value");
  CLI11_PARSE(app, argc, argv);
  try {
    auto cfg = gcslam::config::Config::fromFile(config);
    for (const auto& kv : sets) cfg.applyOverride(kv);
    cfg.checkTopLevelKeys(gcslam::runtime::knownTopLevelKeys());
    const auto ch = gcslam::runtime::Channels::fromYaml(cfg.section("channels"));
    const auto rt = gcslam::runtime::RuntimeParams::fromYaml(cfg.section("runtime"));
    lcm::LCM lcm(url.empty() ? rt.lcm_url : url);
    if (!lcm.good()) throw std::runtime_error("cannot open LCM " + (url.empty() ? rt.lcm_url : url));
    gcslam::odometry::OdometryNode node(lcm, gcslam::odometry::Params::fromYaml(cfg.section("odometry")), ch,
                                        gcslam::NodeOptions{ch.status, rt.status_period_s});
    std::signal(SIGINT, [](int) { g_stop = 1; });
    std::signal(SIGTERM, [](int) { g_stop = 1; });
    while (!g_stop) lcm.handleTimeout(100);
    node.publishStatus();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam-odometry: %s\n", e.what());
    return 1;
  }
}
