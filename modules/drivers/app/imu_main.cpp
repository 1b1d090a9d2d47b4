// gcslam-driver-imu: IMU samples on the IMU channel, from the CSV line protocol (serial, UDP,
// file, stdin) or from an MRPT hardware driver.
#include <CLI/CLI.hpp>

#include <chrono>
#include <thread>

#include "gcslam/common/cli.hpp"
#include "gcslam/drivers/driver_node.hpp"
#include "gcslam/drivers/drivers_config.hpp"
#include "gcslam/drivers/imu_csv.hpp"
#include "gcslam/drivers/line_source.hpp"
#include "gcslam/drivers/mrpt_imu.hpp"

using namespace gcslam;

int main(int argc, char** argv) {
  CLI::App app{"Publish IMU samples on GCSLAM_IMU (CSV lines utime_us,gx,gy,gz,ax,ay,az[,qw,qx,qy,qz], or an MRPT IMU driver)"};
  drivers::DriverMain dm;
  dm.addOptions(&app);
  std::string source;
  app.add_option("--source", source, "serial:/dev/ttyUSB0?baud=N, udp:PORT, file:PATH, stdin or mrpt (drivers.imu.source)");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    dm.open("imu");
    auto p = drivers::DriversParams::fromYaml(dm.stack.config.section("drivers")).imu;
    if (!source.empty()) p.source = source;
    if (p.source.empty()) throw std::runtime_error("no IMU source: give --source or drivers.imu.source");
    drivers::DriverNode node(*dm.lcm, dm.stack, "driver-imu");
    if (p.source == "mrpt") {
      drivers::MrptImuSource src(p.mrpt_class, p.mrpt_ini, p.mrpt_section);
      while (!drivers::DriverMain::stopRequested()) {
        auto s = src.next();
        if (!s) {
          node.maybePublishStatus();
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
          continue;
        }
        s->frame_id = p.frame_id;
        node.setValue("skipped_observations", static_cast<double>(src.skipped()));
        node.publishEvent(std::move(*s));
      }
    } else {
      drivers::LineSource in(p.source);
      log::Throttle throttle(5.0);
      int64_t bad = 0;
      const int64_t lines = drivers::forEachLine(in, node, [&](const std::string& line, int64_t line_no) {
        auto parsed = drivers::parseImuLine(line, in.arrivalUtime(), p.frame_id);
        if (!parsed.error.empty()) {
          ++bad;
          node.setValue("bad_lines", static_cast<double>(bad));
          node.drop("line " + std::to_string(line_no) + ": " + parsed.error);
          if (throttle.ready()) GCSLAM_WARN("imu", in.describe() << " line " << line_no << ": " << parsed.error);
          return;
        }
        if (parsed.sample) node.publishEvent(std::move(*parsed.sample));
      });
      GCSLAM_INFO("imu", "stopped: " << lines << " lines, " << bad << " bad");
    }
    node.publishStatus();
    GCSLAM_INFO("imu", node.published() << " samples published, " << node.drops() << " dropped");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam-driver-imu: %s\n", e.what());
    return 1;
  }
}
