#include "gcslam/drivers/drivers_config.hpp"

#include <algorithm>

namespace gcslam::drivers {

const std::vector<std::string>& driverNames() {
  static const std::vector<std::string> k = {"velodyne", "gps", "imu", "sim"};
  return k;
}

GpsParams GpsParams::fromYaml(const config::Section& s) {
  GpsParams p;
  s.get("source", p.source).get("frame_id", p.frame_id).get("heading_sigma_deg", p.heading_sigma_deg, config::Range::positive(180));
  s.checkNoUnknownKeys();
  return p;
}

ImuParams ImuParams::fromYaml(const config::Section& s) {
  ImuParams p;
  s.get("source", p.source)
      .get("frame_id", p.frame_id)
      .get("mrpt_class", p.mrpt_class)
      .get("mrpt_ini", p.mrpt_ini)
      .get("mrpt_section", p.mrpt_section);
  s.checkNoUnknownKeys();
  if (p.source == "mrpt" && (p.mrpt_class.empty() || p.mrpt_ini.empty() || p.mrpt_section.empty()))
    throw config::ConfigError(s.path() + ": source mrpt needs mrpt_class, mrpt_ini and mrpt_section");
  return p;
}

DriversParams DriversParams::fromYaml(const config::Section& s) {
  DriversParams p;
  s.get("start", p.start).get("sim", p.sim);
  p.velodyne = VelodyneParams::fromYaml(s.sub("velodyne"));
  p.gps = GpsParams::fromYaml(s.sub("gps"));
  p.imu = ImuParams::fromYaml(s.sub("imu"));
  s.checkNoUnknownKeys();
  for (const auto& d : p.start)
    if (std::find(driverNames().begin(), driverNames().end(), d) == driverNames().end())
      throw config::ConfigError(s.path() + ".start: '" + d + "' is not a driver (velodyne, gps, imu, sim)");
  return p;
}

}  // namespace gcslam::drivers
