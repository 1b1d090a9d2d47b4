#pragma once
// Config section `drivers` (modules/drivers/README.md lists every key): which drivers
// `gcslam launch` starts and each driver's settings. No LCM.
#include <string>
#include <vector>

#include "gcslam/common/config.hpp"
#include "gcslam/drivers/velodyne.hpp"

namespace gcslam::drivers {

struct GpsParams {
  std::string source;          ///< LineSource spec (serial:/dev/ttyUSB0?baud=4800, file:..., udp:..., stdin)
  std::string frame_id = "gps";
  double heading_sigma_deg = 0.5;  ///< [deg] of an HDT heading (dual-antenna receivers)
  static GpsParams fromYaml(const config::Section& s);
};

struct ImuParams {
  /// LineSource spec of the CSV line protocol, or "mrpt" for an MRPT hardware driver.
  std::string source;
  std::string frame_id = "body";
  std::string mrpt_class;    ///< source mrpt: CIMUXSens_MT4 (the one this MRPT build drives)
  std::string mrpt_ini;      ///< source mrpt: the INI file of that driver
  std::string mrpt_section;  ///< source mrpt: its section
  static ImuParams fromYaml(const config::Section& s);
};

struct DriversParams {
  std::vector<std::string> start;  ///< drivers `gcslam launch` starts: velodyne, gps, imu, sim
  VelodyneParams velodyne;
  GpsParams gps;
  ImuParams imu;
  std::string sim = "sim:demo";  ///< the scenario gcslam-driver-sim plays in real time
  static DriversParams fromYaml(const config::Section& s);
};

/// The driver names `start` may list.
const std::vector<std::string>& driverNames();

}  // namespace gcslam::drivers
