// gcslam-driver-sim: the simulator as a live sensor set, the stand-in for every driver: its
// LiDAR, IMU, GPS (and wheels) published in real time, stamped from the moment it starts.
#include <CLI/CLI.hpp>

#include <chrono>

#include "gcslam/common/cli.hpp"
#include "gcslam/drivers/driver_node.hpp"
#include "gcslam/drivers/drivers_config.hpp"
#include "gcslam/runtime/player.hpp"

using namespace gcslam;

int main(int argc, char** argv) {
  CLI::App app{"Publish a simulated scenario in real time on the input channels, as live drivers would"};
  drivers::DriverMain dm;
  dm.addOptions(&app);
  std::string scenario;
  double speed = 1.0;
  bool keep_stamps = false;
  app.add_option("--scenario", scenario, "sim:<scenario>[?seed=N&duration=S] (drivers.sim)");
  app.add_option("--speed", speed, "1 = real time; 0 = as fast as possible")->capture_default_str()->check(CLI::Range(0.0, 1000.0));
  app.add_flag("--keep-stamps", keep_stamps, "keep the scenario's own start time instead of the current time");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    // Live sensors stamp with the current time: the scenario starts now.
    if (!keep_stamps) {
      const int64_t now = std::chrono::duration_cast<std::chrono::microseconds>(
                              std::chrono::system_clock::now().time_since_epoch()).count();
      dm.overrides.push_back("simulator.start_utime=" + std::to_string(now));
    }
    dm.open("sim");
    const auto p = drivers::DriversParams::fromYaml(dm.stack.config.section("drivers"));
    runtime::PlayerOptions o;
    o.input = scenario.empty() ? p.sim : scenario;
    o.speed = speed;
    o.progress = false;
    const auto s = runtime::play(*dm.lcm, o, dm.stack, drivers::DriverMain::stopRequested);
    std::string per_channel;
    for (const auto& [channel, n] : s.by_channel) per_channel += " " + channel + "=" + std::to_string(n);
    GCSLAM_INFO("sim", "stopped: " << s.messages << " messages (" << s.scans << " scans) in " << s.wall_s
                                   << " s; published" << per_channel);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam-driver-sim: %s\n", e.what());
    return 1;
  }
}
