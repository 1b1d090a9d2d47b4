// gcslam-driver-velodyne: Velodyne sweeps (live UDP or a pcap) on the LiDAR channel.
#include <CLI/CLI.hpp>

#include <chrono>
#include <thread>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/drivers/driver_node.hpp"
#include "gcslam/drivers/drivers_config.hpp"

using namespace gcslam;

int main(int argc, char** argv) {
  CLI::App app{"Publish Velodyne sweeps (VLP-16, HDL-32E, HDL-64E; live or from a pcap) on GCSLAM_LIDAR"};
  drivers::DriverMain dm;
  dm.addOptions(&app);
  std::string pcap;
  double speed = 1.0;
  app.add_option("--pcap", pcap, "read this pcap instead of the live sensor (drivers.velodyne.pcap)");
  app.add_option("--speed", speed, "pcap pacing: 1 = the recording's rate, 0 = as fast as possible")
      ->capture_default_str()->check(CLI::Range(0.0, 1000.0));
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    dm.open("velodyne");
    auto p = drivers::DriversParams::fromYaml(dm.stack.config.section("drivers")).velodyne;
    if (!pcap.empty()) p.pcap = pcap;
    drivers::VelodyneSource src(p);
    drivers::DriverNode node(*dm.lcm, dm.stack, "driver-velodyne");
    GCSLAM_INFO("velodyne", (p.pcap.empty() ? "listening on UDP port 2368" : "reading " + p.pcap)
                                << ", model " << p.model);
    const auto wall0 = std::chrono::steady_clock::now();
    int64_t utime0 = 0;
    while (!drivers::DriverMain::stopRequested() && !src.finished()) {
      auto s = src.next();
      if (!s) {
        node.maybePublishStatus();
        continue;
      }
      if (!p.pcap.empty() && speed > 0) {
        if (utime0 == 0) utime0 = s->utime;
        std::this_thread::sleep_until(wall0 + std::chrono::microseconds(
                                                  static_cast<int64_t>((s->utime - utime0) / speed)));
      }
      node.setValue("points_last", static_cast<double>(s->points.size()));
      node.setValue("gps_stamped", static_cast<double>(src.satelliteStamped()));
      node.publishEvent(std::move(*s));
    }
    node.publishStatus();
    GCSLAM_INFO("velodyne", "stopped: " << src.sweeps() << " sweeps, " << node.published() << " published, "
                                        << node.drops() << " dropped, " << src.satelliteStamped()
                                        << " stamped by the sensor's GPS");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam-driver-velodyne: %s\n", e.what());
    return 1;
  }
}
