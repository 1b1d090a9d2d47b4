#include "gcslam/drivers/velodyne.hpp"

#include <mrpt/config/CConfigFileMemory.h>
#include <mrpt/hwdrivers/CVelodyneScanner.h>
#include <mrpt/obs/CObservationGPS.h>
#include <mrpt/obs/CObservationVelodyneScan.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "gcslam/common/log.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/io/mrpt_convert.hpp"

namespace gcslam::drivers {

VelodyneParams VelodyneParams::fromYaml(const config::Section& s) {
  VelodyneParams p;
  s.get("model", p.model)
      .get("pcap", p.pcap)
      .get("device_ip", p.device_ip)
      .get("calibration_file", p.calibration_file)
      .get("frame_id", p.frame_id)
      .get("T_body_lidar", p.T_body_lidar)
      .get("min_range_m", p.min_range_m, {0, 10});
  s.checkNoUnknownKeys();
  if (p.model != "VLP16" && p.model != "HDL32" && p.model != "HDL64")
    throw config::ConfigError(s.path() + ".model: '" + p.model +
                              "' is not a model MRPT 2.5 decodes (VLP16, HDL32, HDL64)");
  if (p.T_body_lidar.size() != 6)
    throw config::ConfigError(s.path() + ".T_body_lidar: 6 numbers, x y z [m] roll pitch yaw [deg]");
  for (double v : p.T_body_lidar)
    if (!std::isfinite(v)) throw config::ConfigError(s.path() + ".T_body_lidar: not a finite number");
  return p;
}

struct VelodyneSource::Impl {
  mrpt::hwdrivers::CVelodyneScanner scanner;
  VelodyneParams p;
  Eigen::Isometry3d T_body_lidar = Eigen::Isometry3d::Identity();
  std::vector<int> ring_of_laser;  ///< elevation rank of each laser id
  int64_t last_rmc_utime = 0;      ///< the sensor GPS's last $GPRMC time, 0 if none
};

VelodyneSource::VelodyneSource(const VelodyneParams& p) : impl_(std::make_unique<Impl>()) {
  impl_->p = p;
  impl_->T_body_lidar = fromXyzRpyDeg(p.T_body_lidar);
  if (!p.pcap.empty() && !std::filesystem::exists(p.pcap))
    throw std::runtime_error("Velodyne pcap " + p.pcap + " does not exist");
  // CVelodyneScanner takes its settings from an INI section; pcap_read_fast: we pace replays
  // ourselves (by the stamps), MRPT would otherwise sleep a fixed 100 ms per sweep.
  std::ostringstream ini;
  ini << "[VELODYNE]\nmodel=" << p.model << "\n";
  if (!p.device_ip.empty()) ini << "device_ip=" << p.device_ip << "\n";
  if (!p.pcap.empty()) ini << "pcap_input=" << p.pcap << "\npcap_read_once=true\npcap_read_fast=true\n";
  if (!p.calibration_file.empty()) ini << "calibration_file=" << p.calibration_file << "\n";
  mrpt::config::CConfigFileMemory cfg(ini.str());
  auto& sc = impl_->scanner;
  try {
    sc.loadConfig(cfg, "VELODYNE");
    sc.setPCAPVerbosity(false);
    sc.initialize();
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot open the Velodyne " +
                             (p.pcap.empty() ? std::string("on UDP port 2368") : "pcap " + p.pcap) +
                             ": " + log::conciseMrptError(e.what()));
  }
  // Laser ids are firing order; the stack's rings are ranked by elevation.
  const auto& lasers = sc.getCalibration().laser_corrections;
  std::vector<int> order(lasers.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return lasers[a].verticalCorrection < lasers[b].verticalCorrection;
  });
  impl_->ring_of_laser.assign(lasers.size(), 0);
  for (size_t rank = 0; rank < order.size(); ++rank) impl_->ring_of_laser[order[rank]] = static_cast<int>(rank);
}

VelodyneSource::~VelodyneSource() = default;

std::optional<LidarScan> VelodyneSource::next() {
  if (finished_) return std::nullopt;
  mrpt::obs::CObservationVelodyneScan::Ptr obs;
  mrpt::obs::CObservationGPS::Ptr gps;
  if (!impl_->scanner.getNextObservation(obs, gps)) {
    finished_ = true;  // the pcap's end (live: an error MRPT printed)
    return std::nullopt;
  }
  if (gps) {
    if (const auto* rmc = gps->getMsgByClassPtr<mrpt::obs::gnss::Message_NMEA_RMC>())
      if (rmc->fields.validity_char == 'A')
        impl_->last_rmc_utime = toUtime(rmc->fields.UTCTime.getAsTimestamp(rmc->getDateAsTimestamp()));
  }
  if (!obs) return std::nullopt;
  LidarScan s = io::scanFromVelodyne(*obs);  // decodes the packets (modules/io)
  if (obs->has_satellite_timestamp && impl_->last_rmc_utime > 0) {
    // MRPT takes the hour from the last $GPRMC and the minutes from the packet: across the top
    // of the hour the two disagree by an hour.
    constexpr int64_t hour = 3'600'000'000LL;
    if (s.utime - impl_->last_rmc_utime > hour / 2) s.utime -= hour;
    if (impl_->last_rmc_utime - s.utime > hour / 2) s.utime += hour;
    ++satellite_;
  }
  s.frame_id = impl_->p.frame_id;
  s.T_body_lidar = impl_->T_body_lidar;
  const float min_r2 = static_cast<float>(impl_->p.min_range_m * impl_->p.min_range_m);
  const auto& ring_of = impl_->ring_of_laser;
  s.points.erase(std::remove_if(s.points.begin(), s.points.end(),
                                [&](const LidarPoint& q) { return q.x * q.x + q.y * q.y + q.z * q.z < min_r2; }),
                 s.points.end());
  for (auto& q : s.points)
    if (q.ring >= 0 && static_cast<size_t>(q.ring) < ring_of.size()) q.ring = static_cast<int16_t>(ring_of[q.ring]);
  s.num_rings = static_cast<int>(ring_of.size());
  ++sweeps_;
  return s;
}

}  // namespace gcslam::drivers
