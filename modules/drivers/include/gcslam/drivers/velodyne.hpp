#pragma once
// Velodyne sweeps through MRPT's CVelodyneScanner: live from the sensor's UDP packets or from a
// pcap recording, cut into whole sweeps where the azimuth wraps, decoded with per-point time
// and ring, with the LiDAR's extrinsic from the config. No LCM.
#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>

#include "gcslam/common/config.hpp"
#include "gcslam/common/types.hpp"

namespace gcslam::drivers {

/// Config section `drivers.velodyne`.
struct VelodyneParams {
  std::string model = "VLP16";  ///< VLP16, HDL32 (HDL-32E), HDL64 (HDL-64E): MRPT's model names
  std::string pcap;             ///< a pcap file to read instead of the live sensor
  std::string device_ip;        ///< accept packets from this address only (empty: any)
  std::string calibration_file; ///< Velodyne XML calibration (empty: MRPT's default for the model)
  std::string frame_id = "velodyne";
  std::vector<double> T_body_lidar = {0, 0, 0, 0, 0, 0};  ///< x y z [m], roll pitch yaw [deg]
  double min_range_m = 0.5;     ///< returns closer than this are the vehicle itself
  /// Hours are taken from the sensor's GPS ($GPRMC in the position packets) when it has one;
  /// without, from the host clock when a packet arrives (live) or is read (pcap).
  static VelodyneParams fromYaml(const config::Section& s);
};

class VelodyneSource {
 public:
  explicit VelodyneSource(const VelodyneParams& p);  ///< opens the sensor socket or the pcap
  ~VelodyneSource();
  VelodyneSource(const VelodyneSource&) = delete;
  VelodyneSource& operator=(const VelodyneSource&) = delete;

  /// The next whole sweep, or nullopt when none is complete yet (live: call again) or the pcap
  /// has ended (then `finished()`). Point times are seconds from the sweep's first return;
  /// rings are ranked by elevation (0 = lowest), as every other input of the stack.
  std::optional<LidarScan> next();
  bool finished() const { return finished_; }
  int64_t sweeps() const { return sweeps_; }
  /// Sweeps whose stamps came from the sensor's GPS clock (the rest: the host clock).
  int64_t satelliteStamped() const { return satellite_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  bool finished_ = false;
  int64_t sweeps_ = 0, satellite_ = 0;
};

}  // namespace gcslam::drivers
