#pragma once
// KITTI raw drives (<date>/<date>_drive_NNNN_sync/): HDL-64E scans, 10 Hz OXTS GPS/INS and the
// IMU-to-Velodyne calibration.
//
// - Scans: velodyne_points/data/*.bin (float32 x y z reflectance), also *.bin.xz. Intensity is
//   reflectance x 255 (our intensities are in 0..255, as the rawlog stores them).
// - Per-point time: the HDL-64E turns clockwise once per sweep, starting and ending facing
//   backwards (KITTI's timestamps.txt is the moment it faces forward, the sweep's midpoint), so
//   a point at azimuth a = atan2(y, x) was measured at fraction (pi - a) / (2 pi) of the sweep
//   bounded by timestamps_start.txt and timestamps_end.txt.
// - Ring: points are stored laser by laser, each laser's points in increasing azimuth, cut at
//   one fixed azimuth per scan; the cut is found where the elevation jumps, and the ring index
//   advances each time the unwrapped azimuth passes it.
// - OXTS: IMU samples in the IMU frame (x forward, y left, z up; ax ay az is specific force,
//   wx wy wz angular rate) with the INS attitude, and GPS fixes whose fix type comes from the
//   receiver's position mode and whose sigma is pos_accuracy (vertical: twice that).
// - Reference trajectory: IMU poses from the OXTS by the KITTI devkit's Mercator projection,
//   translated so the first pose is at the origin, rotation R = Rz(yaw) Ry(pitch) Rx(roll).
// - Velocity track: the same attitudes, positions from the OXTS's own east/north/up velocity
//   integrated from the origin. A second reference for odometry: free of the GPS positions'
//   wander (drive 0013: ATE 0.31 m between the two, docs/BENCHMARKS.md), but drifting with
//   any bias of the velocity (the OXTS reports 0.03-0.05 m/s velocity accuracy there).
// - Scans are corrected by kKittiVerticalCorrectionDeg after their times and rings are found.
#include <filesystem>
#include <future>
#include <istream>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "gcslam/common/so3.hpp"
#include "gcslam/common/types.hpp"
#include "gcslam/io/event_source.hpp"

namespace gcslam::io {

/// One OXTS record: the 30 numbers of KITTI's dataformat.txt, in its order, by name.
struct OxtsRecord {
  enum Field {
    kLatDeg, kLonDeg, kAltM,          ///< WGS84 [deg], [deg], [m]
    kRoll, kPitch, kYaw,              ///< [rad] attitude, yaw 0 = east, counter-clockwise
    kVn, kVe, kVf, kVl, kVu,          ///< [m/s] north, east, forward, left, up
    kAx, kAy, kAz, kAf, kAl, kAu,     ///< [m/s^2] specific force, IMU frame; then f, l, u axes
    kWx, kWy, kWz, kWf, kWl, kWu,     ///< [rad/s] angular rate, IMU frame; then f, l, u axes
    kPosAccuracy, kVelAccuracy,       ///< [m], [m/s] reported 1-sigma
    kNavStat, kNumSats, kPosMode, kVelMode, kOriMode,
    kNumFields
  };
  int64_t utime = 0;
  double f[kNumFields] = {};

  /// [m/s^2] accelerometer (x forward, y left, z up).
  Eigen::Vector3d specificForceBody() const { return {f[kAx], f[kAy], f[kAz]}; }
  /// [rad/s] gyro, same axes.
  Eigen::Vector3d angularVelocityBody() const { return {f[kWx], f[kWy], f[kWz]}; }
  /// [m/s] east, north, up.
  Eigen::Vector3d velocityEnu() const { return {f[kVe], f[kVn], f[kVu]}; }
  /// R_world_body = Rz(yaw) Ry(pitch) Rx(roll).
  Eigen::Matrix3d attitude() const { return rotationYpr(f[kYaw], f[kPitch], f[kRoll]); }
};

/// The parsers of a drive's files, on their content (`name` names the file in errors; each throws
/// std::runtime_error on malformed input).
/// timestamps*.txt: one "YYYY-MM-DD HH:MM:SS.fffffffff" per line [us since the epoch, UTC].
std::vector<int64_t> parseKittiTimestamps(std::istream& in, const std::string& name);
/// calib_imu_to_velo.txt: "R: 9 numbers" and "T: 3 numbers"; R must be a rotation.
Eigen::Isometry3d parseImuToVelo(std::istream& in, const std::string& name);
/// One oxts/data/*.txt: 30 numbers.
OxtsRecord parseOxtsRecord(std::istream& in, int64_t utime, const std::string& name);
/// Empty if the record can be a pose on Earth, else what is wrong with it.
std::string checkOxts(const OxtsRecord& r);
/// velodyne_points/data/*.bin: float32 x y z reflectance per point (time and ring unset).
std::vector<LidarPoint> parseKittiScan(const uint8_t* bytes, size_t size, const std::string& name);

/// KITTI's HDL-64E scans sit 0.205 deg too low in elevation (an intrinsic calibration offset
/// of the published data; KISS-ICP corrects it the same way): every point is raised by this
/// angle about the horizontal axis perpendicular to it.
constexpr double kKittiVerticalCorrectionDeg = 0.205;

/// An xz decoder kept from one file to the next. liblzma keeps a stream decoder's dictionary
/// (8 MiB at xz's default preset) when the decoder is initialised again on the same stream, so a
/// drive's scans do not each allocate that memory and fault it in afresh (KITTI 0013: 144 scans
/// of 1.8 MB). One file at a time (a mutex); throws naming the file, as readXzFile.
class XzDecoder {
 public:
  XzDecoder();
  ~XzDecoder();
  XzDecoder(const XzDecoder&) = delete;
  XzDecoder& operator=(const XzDecoder&) = delete;
  std::vector<uint8_t> decode(const std::filesystem::path& path);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class KittiDrive {
 public:
  /// Opens a drive folder; throws std::runtime_error naming what is missing or malformed.
  /// `vertical_correction_deg` is applied to every scan (0 keeps the points as stored).
  explicit KittiDrive(const std::filesystem::path& drive_dir,
                      double vertical_correction_deg = kKittiVerticalCorrectionDeg);

  size_t numScans() const { return scan_files_.size(); }
  /// Loads scan i with per-point time and ring. Throws naming the file on a bad file.
  LidarScan readScan(size_t i) const;
  const std::filesystem::path& scanFile(size_t i) const { return scan_files_.at(i); }
  int64_t scanStartUtime(size_t i) const { return scan_start_.at(i); }

  const std::vector<OxtsRecord>& oxts() const { return oxts_; }
  /// OXTS records dropped because they cannot be a pose (non-finite, latitude at a pole, ...).
  const std::vector<InputDamage>& oxtsDamage() const { return oxts_damage_; }
  /// Scan files missing from the drive (the others matched to their timestamps by the index in
  /// their names), one entry per run of missing ones.
  const std::vector<InputDamage>& scanDamage() const { return scan_damage_; }
  ImuSample imu(size_t i) const;
  GpsFix gps(size_t i) const;
  /// T_imu_velo: maps Velodyne coordinates into the IMU (body) frame.
  const Eigen::Isometry3d& T_body_lidar() const { return T_body_lidar_; }
  std::vector<StampedPose> referenceTrajectory() const;
  /// The OXTS attitudes with positions integrated from its velocity (ve vn vu, trapezoid rule).
  std::vector<StampedPose> velocityTrack() const;
  const std::filesystem::path& dir() const { return dir_; }

 private:
  void matchScansToTimestamps(const std::filesystem::path& velo, const std::vector<int64_t>& start,
                              const std::vector<int64_t>& end);
  std::filesystem::path dir_;
  std::vector<std::filesystem::path> scan_files_;
  std::vector<int64_t> scan_start_, scan_end_;
  std::vector<OxtsRecord> oxts_;
  std::vector<InputDamage> oxts_damage_, scan_damage_;
  Eigen::Isometry3d T_body_lidar_ = Eigen::Isometry3d::Identity();
  double vertical_correction_rad_ = 0;
  std::shared_ptr<XzDecoder> xz_ = std::make_shared<XzDecoder>();  ///< shared by copies
};

/// Pose at `utime` between the samples of `traj` (sorted by time): linear in position, slerp in
/// rotation. Outside the samples it extrapolates the first or last interval at constant velocity
/// for at most one interval (KITTI's first scan starts ~70 ms before the first OXTS record), and
/// clamps beyond that.
StampedPose interpolatePose(const std::vector<StampedPose>& traj, int64_t utime);

/// Assigns t (from azimuth) and ring to points in KITTI storage order. Exposed for tests.
void kittiPointTimesAndRings(std::vector<LidarPoint>& points, float sweep_duration);

/// Every scan, IMU sample and GPS fix of a drive in timestamp order. Scans load lazily, the
/// next one on a second thread while the caller works on the current one.
class KittiSource : public EventSource {
 public:
  explicit KittiSource(const std::filesystem::path& drive_dir,
                       double vertical_correction_deg = kKittiVerticalCorrectionDeg);
  std::optional<SensorEvent> next() override;
  double progress() const override;
  int64_t totalScans() const override { return static_cast<int64_t>(drive_.numScans()); }
  std::string describe() const override;
  /// The OXTS reference interpolated at every scan's start (the time of the scans' poses).
  std::optional<std::vector<StampedPose>> groundTruth() const override;
  /// The drive's velocity track (KittiDrive::velocityTrack) at every scan's start.
  std::vector<StampedPose> velocityReference() const;
  const KittiDrive& drive() const { return drive_; }
  /// Scan files that could not be read (each skipped).
  std::vector<InputDamage> damage() const override { return damage_; }

 private:
  struct Item {
    int64_t utime;
    int kind;  ///< 0 scan, 1 imu, 2 gps
    size_t index;
  };
  void prefetchFrom(size_t pos);
  std::vector<StampedPose> atScanStarts(const std::vector<StampedPose>& traj) const;
  KittiDrive drive_;
  std::vector<Item> order_;
  size_t pos_ = 0;
  size_t prefetched_index_ = SIZE_MAX;  ///< scan index being loaded by prefetch_
  std::future<LidarScan> prefetch_;
  std::vector<InputDamage> damage_;
};

/// Decompresses an .xz file into memory; throws naming the file on error.
std::vector<uint8_t> readXzFile(const std::filesystem::path& path);

}  // namespace gcslam::io
