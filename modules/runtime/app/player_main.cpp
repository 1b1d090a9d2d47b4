// gcslam-player: publishes a rawlog, LCM log, KITTI drive or simulation on the input channels.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/stop.hpp"
#include "gcslam/runtime/player.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Publish a rawlog, LCM log, KITTI drive or simulation on GC-SLAM's input channels"};
  gcslam::runtime::PlayerOptions o;
  std::string config_path, url;
  std::vector<std::string> overrides;
  app.add_option("input", o.input, "rawlog, LCM log, KITTI raw drive folder or sim:<scenario>[?seed=N&duration=S]")->required();
  app.add_option("--config", config_path, "YAML config (channel names, runtime.lcm_url)");
  app.add_option("--lcm-url", url, "LCM URL (default: runtime.lcm_url of the config)");
  app.add_option("--speed", o.speed, "1 = real time, 0 = as fast as possible")->capture_default_str();
  app.add_option("--start", o.start_s, "skip this many seconds of input")->capture_default_str();
  app.add_option("--start-utime", o.start_utime, "skip every message stamped before this time [us] (gcslam launch --resume)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--duration", o.duration_s, "play this many seconds (0 = all)")->capture_default_str();
  app.add_option("--set", overrides, "override a config value, key=value");
  app.add_flag("!--no-progress", o.progress, "no progress output");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    const auto stack = gcslam::lcm::loadStackConfig(config_path, overrides);
    if (url.empty()) url = stack.runtime.lcm_url;
    ::lcm::LCM lcm(url);
    if (!lcm.good()) throw std::runtime_error("cannot open LCM " + url);
    gcslam::stop::onSignals();
    const auto s = gcslam::runtime::play(lcm, o, stack, gcslam::stop::requested);
    std::printf("published %lld messages (%lld scans), %.1f MB in %.2f s: %.1f MB/s\n",
                static_cast<long long>(s.messages), static_cast<long long>(s.scans), s.bytes / 1e6,
                s.wall_s, s.wall_s > 0 ? s.bytes / 1e6 / s.wall_s : 0.0);
    // Per channel, as gcslam-driver-sim says it: bench_live counts what the stack lost against it.
    std::string per_channel;
    for (const auto& [channel, n] : s.by_channel) per_channel += " " + channel + "=" + std::to_string(n);
    std::printf("published per channel:%s\n", per_channel.c_str());
    int64_t rejected = 0;
    for (const auto& [reason, n] : s.rejected) rejected += n;
    if (rejected > 0)
      std::fprintf(stderr, "gcslam-player: %lld input records failed validation and were not published\n",
                   static_cast<long long>(rejected));
    for (const auto& d : s.damage) std::fprintf(stderr, "gcslam-player: input damaged: %s\n", d.describe().c_str());
    if (!s.damage.empty()) {
      std::fprintf(stderr, "gcslam-player: partial: everything before the damage was published (exit code %d)\n",
                   gcslam::kExitPartial);
      return gcslam::kExitPartial;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam-player: %s\n", e.what());
    return 1;
  }
}
