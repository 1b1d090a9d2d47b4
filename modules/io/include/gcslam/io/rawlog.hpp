#pragma once
// Streaming MRPT rawlog I/O, one observation at a time (a multi-GB rawlog is never loaded).
//
// How our events map to MRPT observations (see modules/io/README.md for the reasons):
//   LidarScan -> CObservationVelodyneScan with its generated `point_cloud` filled: x y z,
//                intensity (uint8, clamped to 0..255), laser_id = ring, per-point timestamp;
//                timestamp = sweep start, sensorPose = T_body_lidar, sensorLabel = frame_id.
//                MRPT serialises no sweep end: on read, sweep_duration = the latest point time
//                (0.1 % short of the nominal sweep on KITTI) and num_rings = max ring + 1.
//   ImuSample -> CObservationIMU (IMU_WX..WZ, IMU_X_ACC..Z_ACC, IMU_ORI_QUAT_* if present).
//   GpsFix    -> CObservationGPS with a Novatel BESTPOS (position, ENU sigmas, solution type)
//                and, with a heading, INSPVAS (azimuth). MRPT 2.5.8 cannot read INSCOVS back,
//                so off-diagonal covariance terms and the heading sigma are not kept.
//   WheelOdom -> CObservationOdometry (velocityLocal vx, vy, wz; odometry = dead reckoning).
// Reading also accepts observations inside CSensoryFrame and NMEA GGA GPS messages, and
// Velodyne scans that hold only raw packets (the point cloud is generated on read).
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "gcslam/common/types.hpp"
#include "gcslam/io/event_source.hpp"

namespace gcslam::io {

/// Registers the MRPT classes the rawlog code needs. Debian links with --as-needed, so without
/// an explicit call the maps and obs libraries may be dropped and deserialization then fails
/// with "class ... not registered".
void registerMrptClasses();

class RawlogWriter {
 public:
  /// Writes to a temporary file beside `path`; close() renames it onto `path`.
  /// `compression_level` 0-9 (gzip; 0 = uncompressed).
  explicit RawlogWriter(const std::filesystem::path& path, int compression_level = 1);
  ~RawlogWriter();  ///< discards the temporary file unless close() succeeded
  void write(const SensorEvent& e);
  void close();
  int64_t count() const { return count_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int64_t count_ = 0;
};

class RawlogReader : public EventSource {
 public:
  /// Throws std::runtime_error if the file cannot be opened. A record whose size fields ask
  /// for more than `max_record_bytes` is damage (DamagedInput), never an allocation.
  explicit RawlogReader(const std::filesystem::path& path, uint64_t max_record_bytes = 512ull << 20);
  ~RawlogReader() override;
  std::optional<SensorEvent> next() override;
  double progress() const override;
  std::string describe() const override;
  std::map<std::string, int64_t> unused() const override;
  std::vector<InputDamage> damage() const override;
  /// Observations of classes we do not use (images, 2D scans...), skipped.
  int64_t skipped() const { return skipped_; }
  int64_t recordIndex() const { return record_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int64_t record_ = 0, skipped_ = 0;
};

}  // namespace gcslam::io
