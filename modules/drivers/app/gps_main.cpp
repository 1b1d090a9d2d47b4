// gcslam-driver-gps: NMEA GPS (serial port, UDP, file or stdin) on the GPS channel.
#include <CLI/CLI.hpp>

#include "gcslam/common/cli.hpp"
#include "gcslam/drivers/driver_node.hpp"
#include "gcslam/drivers/drivers_config.hpp"
#include "gcslam/drivers/line_source.hpp"
#include "gcslam/drivers/nmea.hpp"

using namespace gcslam;

int main(int argc, char** argv) {
  CLI::App app{"Publish NMEA GPS fixes (GGA with RMC dates and HDT headings) on GCSLAM_GPS"};
  drivers::DriverMain dm;
  dm.addOptions(&app);
  std::string source;
  app.add_option("--source", source, "serial:/dev/ttyUSB0?baud=4800, udp:PORT, file:PATH or stdin (drivers.gps.source)");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    dm.open("gps");
    auto p = drivers::DriversParams::fromYaml(dm.stack.config.section("drivers")).gps;
    if (!source.empty()) p.source = source;
    if (p.source.empty()) throw std::runtime_error("no GPS source: give --source or drivers.gps.source");
    drivers::LineSource in(p.source);
    drivers::NmeaDecoder dec(p.frame_id, p.heading_sigma_deg);
    drivers::DriverNode node(*dm.lcm, dm.stack, "driver-gps");
    log::Throttle throttle(5.0);
    drivers::forEachLine(in, node, [&](const std::string& line, int64_t line_no) {
      const auto before = dec.stats();
      auto fix = dec.decodeLine(line);
      const auto& st = dec.stats();
      if (st.bad_checksum + st.malformed > before.bad_checksum + before.malformed && throttle.ready())
        GCSLAM_WARN("gps", in.describe() << " line " << line_no << ": " << dec.lastError());
      node.setValue("sentences", static_cast<double>(st.sentences));
      node.setValue("bad_checksum", static_cast<double>(st.bad_checksum));
      node.setValue("malformed", static_cast<double>(st.malformed));
      node.setValue("undated_fixes", static_cast<double>(st.no_date));
      if (fix) node.publishEvent(std::move(*fix));
      else node.maybePublishStatus();
    });
    node.publishStatus();
    const auto& st = dec.stats();
    GCSLAM_INFO("gps", "stopped: " << st.sentences << " sentences, " << node.published() << " fixes published, "
                                   << st.bad_checksum << " bad checksums, " << st.malformed << " malformed, "
                                   << st.unused << " of unused types");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gcslam-driver-gps: %s\n", e.what());
    return 1;
  }
}
