#include "gcslam/io/rawlog.hpp"
#include "gcslam/io/mrpt_convert.hpp"

#include <mrpt/io/CStream.h>
#include <zlib.h>
#include <mrpt/io/CFileGZOutputStream.h>
#include <mrpt/maps/registerAllClasses.h>
#include <mrpt/obs/CObservationGPS.h>
#include <mrpt/obs/CObservationIMU.h>
#include <mrpt/obs/CObservationOdometry.h>
#include <mrpt/obs/CObservationVelodyneScan.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/obs/registerAllClasses.h>
#include <mrpt/serialization/CArchive.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <stdexcept>

#include "gcslam/common/alloc_guard.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/log.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/time.hpp"

namespace gcslam::io {

using namespace mrpt::obs;
namespace nv = mrpt::obs::gnss;

void registerMrptClasses() {
  static std::once_flag once;
  std::call_once(once, [] {
    mrpt::obs::registerAllClasses_mrpt_obs();
    mrpt::maps::registerAllClasses_mrpt_maps();
  });
}

namespace {

// MRPT 2.5.8 cannot deserialise Novatel INSCOVS, so a rawlog keeps the ENU position covariance
// as BESTPOS sigmas (diagonal) and no heading sigma: headings read back get this 1-sigma, a
// dual-antenna RTK receiver's typical figure for a 1-2 m baseline.
constexpr double kRawlogHeadingSigmaRad = 0.2 * M_PI / 180.0;


nv::nv_oem6_position_type::nv_position_type_t toNovatel(FixType t) {
  using namespace nv::nv_oem6_position_type;
  switch (t) {
    case FixType::Fixed: return NARROW_INT;
    case FixType::Float: return NARROW_FLOAT;
    case FixType::Dgps: return PSRDIFF;
    case FixType::Single: return SINGLE;
    case FixType::None: return NONE;
  }
  return NONE;
}

FixType fromNovatel(uint32_t t) {
  using namespace nv::nv_oem6_position_type;
  switch (t) {
    case NARROW_INT: case L1_INT: case WIDE_INT: case INS_RTKFIXED: return FixType::Fixed;
    case NARROW_FLOAT: case L1_FLOAT: case IONOFREE_FLOAT: case INS_RTKFLOAT:
      return FixType::Float;
    case PSRDIFF: case INS_PSRDIFF: case WAAS: case OMNISTAR: return FixType::Dgps;
    case SINGLE: case INS_PSRSP: return FixType::Single;
    default: return FixType::None;
  }
}

FixType fromGgaQuality(int q) {
  switch (q) {
    case 4: return FixType::Fixed;  // RTK fixed
    case 5: return FixType::Float;  // RTK float
    case 2: case 3: case 9: return FixType::Dgps;
    case 1: case 6: return FixType::Single;  // 6: dead reckoning, treated as single
    default: return FixType::None;
  }
}

CObservation::Ptr toObservation(const LidarScan& s) {
  auto o = std::make_shared<CObservationVelodyneScan>();
  o->timestamp = fromUtime(s.utime);
  o->sensorLabel = s.frame_id;
  o->sensorPose = toMrpt(s.T_body_lidar);
  auto& pc = o->point_cloud;
  const size_t n = s.points.size();
  pc.reserve(n);
  pc.x.resize(n);
  pc.y.resize(n);
  pc.z.resize(n);
  pc.intensity.resize(n);
  pc.timestamp.resize(n);
  pc.laser_id.resize(n);
  const int64_t t0_ticks = o->timestamp.time_since_epoch().count();
  for (size_t i = 0; i < n; ++i) {
    const auto& p = s.points[i];
    pc.x[i] = p.x;
    pc.y[i] = p.y;
    pc.z[i] = p.z;
    pc.intensity[i] = static_cast<uint8_t>(std::clamp(std::lround(p.intensity), 0L, 255L));
    pc.laser_id[i] = p.ring;
    // 100 ns ticks: per-point time keeps 0.1 us resolution.
    pc.timestamp[i] = mrpt::Clock::time_point(
        mrpt::Clock::duration(t0_ticks + std::llround(static_cast<double>(p.t) * 1e7)));
  }
  return o;
}

CObservation::Ptr toObservation(const ImuSample& s) {
  auto o = std::make_shared<CObservationIMU>();
  o->timestamp = fromUtime(s.utime);
  o->sensorLabel = s.frame_id;
  o->set(IMU_WX, s.angular_velocity.x());
  o->set(IMU_WY, s.angular_velocity.y());
  o->set(IMU_WZ, s.angular_velocity.z());
  o->set(IMU_X_ACC, s.specific_force.x());
  o->set(IMU_Y_ACC, s.specific_force.y());
  o->set(IMU_Z_ACC, s.specific_force.z());
  if (s.q_world_body) {
    o->set(IMU_ORI_QUAT_W, s.q_world_body->w());
    o->set(IMU_ORI_QUAT_X, s.q_world_body->x());
    o->set(IMU_ORI_QUAT_Y, s.q_world_body->y());
    o->set(IMU_ORI_QUAT_Z, s.q_world_body->z());
  }
  return o;
}

CObservation::Ptr toObservation(const GpsFix& f) {
  auto o = std::make_shared<CObservationGPS>();
  o->timestamp = fromUtime(f.utime);
  o->sensorLabel = f.frame_id;
  o->has_satellite_timestamp = true;
  nv::Message_NV_OEM6_BESTPOS pos;
  pos.fields.solution_stat = f.fix_type == FixType::None
                                 ? nv::nv_oem6_solution_status::INSUFFICIENT_OBS
                                 : nv::nv_oem6_solution_status::SOL_COMPUTED;
  pos.fields.position_type = toNovatel(f.fix_type);
  pos.fields.lat = f.latitude_deg;
  pos.fields.lon = f.longitude_deg;
  pos.fields.hgt = f.altitude_m;
  pos.fields.undulation = 0;  // hgt holds the ellipsoidal height
  pos.fields.lat_sigma = static_cast<float>(std::sqrt(std::max(0.0, f.cov_enu(1, 1))));
  pos.fields.lon_sigma = static_cast<float>(std::sqrt(std::max(0.0, f.cov_enu(0, 0))));
  pos.fields.hgt_sigma = static_cast<float>(std::sqrt(std::max(0.0, f.cov_enu(2, 2))));
  pos.fields.num_sats_sol = static_cast<uint8_t>(std::clamp(f.num_satellites, 0, 255));
  pos.fields.num_sats_tracked = pos.fields.num_sats_sol;
  o->setMsg(pos);
  if (f.heading_enu_rad) {
    // INSPVAS azimuth is clockwise from north [deg].
    nv::Message_NV_OEM6_INSPVAS att;
    att.fields.lat = f.latitude_deg;
    att.fields.lon = f.longitude_deg;
    att.fields.hgt = f.altitude_m;
    att.fields.azimuth = 90.0 - *f.heading_enu_rad * 180.0 / M_PI;
    att.fields.ins_status = nv::nv_oem6_ins_status_type::INS_SOLUTION_GOOD;
    o->setMsg(att);
  }
  return o;
}

CObservation::Ptr toObservation(const WheelOdom& w, mrpt::poses::CPose2D& dead_reckoning,
                                std::optional<int64_t>& last_utime) {
  // CObservationOdometry wants an accumulated 2D pose: integrate the planar velocities (not
  // across a gap of a second or more, where the velocities say nothing of the motion).
  constexpr double kMaxIntegrationStepS = 1.0;
  if (last_utime) {
    const double dt = utimeToSeconds(w.utime - *last_utime);
    if (dt > 0 && dt < kMaxIntegrationStepS) {
      const mrpt::poses::CPose2D step(w.linear_velocity.x() * dt, w.linear_velocity.y() * dt,
                                      w.angular_velocity.z() * dt);
      dead_reckoning = dead_reckoning + step;
    }
  }
  last_utime = w.utime;
  auto o = std::make_shared<CObservationOdometry>();
  o->timestamp = fromUtime(w.utime);
  o->sensorLabel = w.frame_id;
  o->odometry = dead_reckoning;
  o->hasVelocities = true;
  o->velocityLocal = mrpt::math::TTwist2D(w.linear_velocity.x(), w.linear_velocity.y(),
                                          w.angular_velocity.z());
  return o;
}

/// MRPT stamps every return of a packet with the packet's time (1.3 ms apart on a VLP-16: 2.7 cm
/// of motion at 20 m/s). The head turns at a steady rate, so a return's own time follows from
/// its azimuth: t = t_first + (azimuth - azimuth_first) / rate, the rate measured over the sweep
/// with the sensor's own microsecond clock. A time more than a packet from MRPT's is kept.
/// `timing` holds the packets as the sensor sent them (`o` itself, or the sweep whose second
/// firings `o` carries).
void refinePointTimes(mrpt::obs::CObservationVelodyneScan& o, const mrpt::obs::CObservationVelodyneScan& timing) {
  mrpt::obs::CObservationVelodyneScan::TGeneratePointCloudParameters gp;
  gp.generatePerPointTimestamp = true;
  gp.generatePerPointAzimuth = true;
  gp.minDistance = 0.0f;
  o.generatePointCloud(gp);
  auto& pc = o.point_cloud;
  const auto& pk = timing.scan_packets;
  if (pk.size() < 2 || pc.azimuth.size() != pc.size() || pc.timestamp.size() != pc.size()) return;
  constexpr int64_t hour_us = 3'600'000'000LL;
  const int64_t span_us = ((int64_t(pk.back().gps_timestamp()) - int64_t(pk.front().gps_timestamp())) % hour_us + hour_us) % hour_us;
  const int span_az = ((int(pk.back().blocks[0].rotation()) - int(pk.front().blocks[0].rotation())) % 36000 + 36000) % 36000;
  if (span_us <= 0 || span_az <= 0) return;
  const double us_per_az = double(span_us) / span_az;  // per 0.01 deg
  const double packet_us = double(span_us) / double(pk.size() - 1);
  const double az0 = pk.front().blocks[0].rotation();
  const int64_t t0_ticks = timing.timestamp.time_since_epoch().count();
  for (size_t i = 0; i < pc.size(); ++i) {
    double d = std::fmod(pc.azimuth[i] * 100.0 - az0, 36000.0);
    if (d < 0) d += 36000.0;
    const int64_t ticks = t0_ticks + std::llround(d * us_per_az * 10.0);  // 100 ns ticks
    const int64_t mrpt_ticks = pc.timestamp[i].time_since_epoch().count();
    if (std::abs(double(ticks - mrpt_ticks)) <= 10.0 * 1.5 * packet_us)
      pc.timestamp[i] = mrpt::Clock::time_point(mrpt::Clock::duration(ticks));
  }
}

/// MRPT 2.5.8 decodes only the first of the two firing sequences of each VLP-16 block
/// (docs/DECISIONS.md 61, measured with the VLP-16 encoder of modules/drivers). The second one is decoded by MRPT too: a copy of the sweep's packets
/// whose blocks carry their second firing in the first firing's place, at the azimuth the
/// second firing was measured at (halfway to the next block's), goes through the same
/// generatePointCloud and its returns are appended.
void addSecondFirings(mrpt::obs::CObservationVelodyneScan& o) {
  using Scan = mrpt::obs::CObservationVelodyneScan;
  constexpr size_t kBlockBytes = 100, kFiringBytes = 16 * 3;
  static_assert(sizeof(Scan::TVelodyneRawPacket) == 1206, "Velodyne data packet layout");
  Scan second;
  second.timestamp = o.timestamp;
  second.calibration = o.calibration;
  second.maxRange = o.maxRange;
  second.sensorPose = o.sensorPose;
  second.scan_packets.reserve(o.scan_packets.size());
  for (size_t k = 0; k < o.scan_packets.size(); ++k) {
    uint8_t b[1206];
    std::memcpy(b, &o.scan_packets[k], sizeof b);
    uint16_t az[12];
    for (int i = 0; i < 12; ++i) az[i] = static_cast<uint16_t>(b[i * kBlockBytes + 2] | (b[i * kBlockBytes + 3] << 8));
    for (int i = 0; i < 12; ++i) {
      // The step to the next block (the last block: the step before it), as MRPT interpolates.
      const int step = i < 11 ? (az[i + 1] - az[i] + 36000) % 36000 : (az[11] - az[10] + 36000) % 36000;
      const uint16_t mid = static_cast<uint16_t>((az[i] + step / 2) % 36000);
      uint8_t* blk = b + i * kBlockBytes;
      blk[2] = static_cast<uint8_t>(mid & 0xff);
      blk[3] = static_cast<uint8_t>(mid >> 8);
      std::memmove(blk + 4, blk + 4 + kFiringBytes, kFiringBytes);
      std::memset(blk + 4 + kFiringBytes, 0, kFiringBytes);
    }
    Scan::TVelodyneRawPacket pkt;
    std::memcpy(&pkt, b, sizeof b);
    second.scan_packets.push_back(pkt);
  }
  refinePointTimes(second, o);
  auto& a = o.point_cloud;
  const auto& c = second.point_cloud;
  a.x.insert(a.x.end(), c.x.begin(), c.x.end());
  a.y.insert(a.y.end(), c.y.begin(), c.y.end());
  a.z.insert(a.z.end(), c.z.begin(), c.z.end());
  a.intensity.insert(a.intensity.end(), c.intensity.begin(), c.intensity.end());
  a.timestamp.insert(a.timestamp.end(), c.timestamp.begin(), c.timestamp.end());
  a.azimuth.insert(a.azimuth.end(), c.azimuth.begin(), c.azimuth.end());
  a.laser_id.insert(a.laser_id.end(), c.laser_id.begin(), c.laser_id.end());
}

std::optional<SensorEvent> fromVelodyne(CObservationVelodyneScan& o) {
  if (o.point_cloud.size() == 0 && !o.scan_packets.empty()) {
    // Raw packets (a driver, or a rawlog MRPT recorded): MRPT decodes them, the returns get
    // their own times, and a VLP-16's second firings are decoded too.
    refinePointTimes(o, o);
    if (o.calibration.laser_corrections.size() == 16) addSecondFirings(o);
  }
  LidarScan s;
  s.utime = toUtime(o.timestamp);
  s.frame_id = o.sensorLabel.empty() ? "lidar" : o.sensorLabel;
  s.T_body_lidar = toEigen(o.sensorPose);
  const auto& pc = o.point_cloud;
  const size_t n = pc.size();
  const bool has_t = pc.timestamp.size() == n;
  const bool has_ring = pc.laser_id.size() == n;
  if (pc.y.size() != n || pc.z.size() != n || pc.intensity.size() != n)
    throw std::runtime_error("Velodyne point cloud with inconsistent field sizes");
  // Drivers stamp a sweep at its first or its last packet: the sweep starts at whichever is
  // earlier, the observation stamp or the earliest point.
  // Point times more than a minute from the observation's stamp are corrupt (a sweep lasts
  // 0.05-0.2 s): they do not move the sweep start, and their points get a non-finite time, for
  // the input validation to drop and count (found by fuzz_rawlog: the differences overflowed).
  const int64_t stamp_ticks = o.timestamp.time_since_epoch().count();
  constexpr int64_t kMaxOffsetTicks = 600'000'000;  // 60 s in 100 ns ticks
  auto plausible = [&](int64_t ticks) {
    return (ticks >= stamp_ticks ? static_cast<uint64_t>(ticks) - static_cast<uint64_t>(stamp_ticks)
                                 : static_cast<uint64_t>(stamp_ticks) - static_cast<uint64_t>(ticks)) <=
           static_cast<uint64_t>(kMaxOffsetTicks);
  };
  int64_t t0_ticks = stamp_ticks;
  if (has_t)
    for (const auto& t : pc.timestamp)
      if (plausible(t.time_since_epoch().count())) t0_ticks = std::min<int64_t>(t0_ticks, t.time_since_epoch().count());
  s.utime = toUtime(mrpt::Clock::time_point(mrpt::Clock::duration(t0_ticks)));
  s.points.resize(n);
  int max_ring = -1;
  float max_t = 0;
  for (size_t i = 0; i < n; ++i) {
    auto& p = s.points[i];
    p.x = pc.x[i];
    p.y = pc.y[i];
    p.z = pc.z[i];
    p.intensity = pc.intensity[i];
    p.ring = has_ring ? pc.laser_id[i] : -1;
    const int64_t ticks = has_t ? pc.timestamp[i].time_since_epoch().count() : t0_ticks;
    p.t = !has_t ? 0.0f
          : plausible(ticks) ? static_cast<float>((ticks - t0_ticks) * 1e-7)
                             : std::numeric_limits<float>::quiet_NaN();
    max_ring = std::max<int>(max_ring, p.ring);
    max_t = std::max(max_t, p.t);
  }
  s.num_rings = max_ring + 1;
  s.sweep_duration = has_t && max_t > 0 ? max_t : 0.1f;
  return s;
}

std::optional<SensorEvent> fromImu(const CObservationIMU& o) {
  // MRPT reads dataIsPresent's bools as raw bytes, so a corrupt file can hold values other than
  // 0 and 1, which are not bools: read their bytes (found by fuzz_rawlog, UBSan).
  static_assert(sizeof(bool) == 1, "dataIsPresent's bytes are its bools");
  const auto* raw = reinterpret_cast<const unsigned char*>(o.dataIsPresent.data());
  auto has = [&](size_t i) { return i < o.dataIsPresent.size() && raw[i] != 0; };
  if (!has(IMU_WX) || !has(IMU_WY) || !has(IMU_WZ) || !has(IMU_X_ACC) || !has(IMU_Y_ACC) ||
      !has(IMU_Z_ACC))
    return std::nullopt;  // not a 6-axis sample
  ImuSample s;
  s.utime = toUtime(o.timestamp);
  s.frame_id = o.sensorLabel.empty() ? "body" : o.sensorLabel;
  const auto& m = o.rawMeasurements;
  s.angular_velocity = Eigen::Vector3d(m[IMU_WX], m[IMU_WY], m[IMU_WZ]);
  s.specific_force = Eigen::Vector3d(m[IMU_X_ACC], m[IMU_Y_ACC], m[IMU_Z_ACC]);
  if (has(IMU_ORI_QUAT_W) && has(IMU_ORI_QUAT_X) && has(IMU_ORI_QUAT_Y) && has(IMU_ORI_QUAT_Z))
    s.q_world_body = Eigen::Quaterniond(m[IMU_ORI_QUAT_W], m[IMU_ORI_QUAT_X], m[IMU_ORI_QUAT_Y],
                                        m[IMU_ORI_QUAT_Z]);
  // A sensor's mounting pose other than identity rotates the sample into the body frame.
  const Eigen::Isometry3d T = toEigen(o.sensorPose);
  if (!T.linear().isIdentity(1e-12)) {
    s.angular_velocity = T.linear() * s.angular_velocity;
    s.specific_force = T.linear() * s.specific_force;
    if (s.q_world_body)
      s.q_world_body = *s.q_world_body * Eigen::Quaterniond(T.linear()).conjugate();
  }
  return s;
}

// Non-const: the const getMsgByClassPtr() of MRPT 2.5.8 does not compile.
std::optional<SensorEvent> fromGps(CObservationGPS& o) {
  GpsFix f;
  f.utime = toUtime(o.timestamp);
  f.frame_id = o.sensorLabel.empty() ? "gps" : o.sensorLabel;
  if (const auto* pos = o.getMsgByClassPtr<nv::Message_NV_OEM6_BESTPOS>()) {
    f.latitude_deg = pos->fields.lat;
    f.longitude_deg = pos->fields.lon;
    f.altitude_m = pos->fields.hgt + pos->fields.undulation;
    f.fix_type = pos->fields.solution_stat == nv::nv_oem6_solution_status::SOL_COMPUTED
                     ? fromNovatel(pos->fields.position_type)
                     : FixType::None;
    f.num_satellites = pos->fields.num_sats_sol;
    f.cov_enu = Eigen::Vector3d(pos->fields.lon_sigma * pos->fields.lon_sigma,
                                pos->fields.lat_sigma * pos->fields.lat_sigma,
                                pos->fields.hgt_sigma * pos->fields.hgt_sigma)
                    .asDiagonal();
  } else if (const auto* gga = o.getMsgByClassPtr<nv::Message_NMEA_GGA>()) {
    f.latitude_deg = gga->fields.latitude_degrees;
    f.longitude_deg = gga->fields.longitude_degrees;
    f.altitude_m = gga->fields.altitude_meters + gga->fields.geoidal_distance;
    f.fix_type = fromGgaQuality(gga->fields.fix_quality);
    f.num_satellites = static_cast<int>(gga->fields.satellitesUsed);
    // The receiver's HDOP scales the fix type's error (sigma = HDOP x UERE); 0 means absent.
    const double hdop = gga->fields.HDOP > 0 && std::isfinite(gga->fields.HDOP) ? gga->fields.HDOP : 1.0;
    const double sh = fixTypeSigmaM(f.fix_type) * hdop, sv = 2.0 * sh;
    f.cov_enu = Eigen::Vector3d(sh * sh, sh * sh, sv * sv).asDiagonal();
  } else {
    return std::nullopt;  // no position message
  }
  if (const auto* att = o.getMsgByClassPtr<nv::Message_NV_OEM6_INSPVAS>()) {
    f.heading_enu_rad = (90.0 - att->fields.azimuth) * M_PI / 180.0;
    f.heading_sigma_rad = kRawlogHeadingSigmaRad;
  }
  return f;
}

std::optional<SensorEvent> fromOdometry(const CObservationOdometry& o) {
  if (!o.hasVelocities) return std::nullopt;
  WheelOdom w;
  w.utime = toUtime(o.timestamp);
  w.frame_id = o.sensorLabel.empty() ? "body" : o.sensorLabel;
  w.linear_velocity = Eigen::Vector3d(o.velocityLocal.vx, o.velocityLocal.vy, 0);
  w.angular_velocity = Eigen::Vector3d(0, 0, o.velocityLocal.omega);
  return w;
}

}  // namespace

LidarScan scanFromVelodyne(CObservationVelodyneScan& o) { return std::get<LidarScan>(*fromVelodyne(o)); }

std::optional<GpsFix> fixFromGps(CObservationGPS& o) {
  auto e = fromGps(o);
  if (!e) return std::nullopt;
  return std::get<GpsFix>(*e);
}

std::optional<ImuSample> sampleFromImu(const CObservationIMU& o) {
  auto e = fromImu(o);
  if (!e) return std::nullopt;
  return std::get<ImuSample>(*e);
}

struct RawlogWriter::Impl {
  AtomicFile file;
  mrpt::io::CFileGZOutputStream out;
  mrpt::poses::CPose2D dead_reckoning;
  std::optional<int64_t> last_wheel_utime;
  bool closed = false;
  explicit Impl(const std::filesystem::path& p) : file(p) {}
};

RawlogWriter::RawlogWriter(const std::filesystem::path& path, int compression_level)
    : impl_(std::make_unique<Impl>(path)) {
  registerMrptClasses();
  std::string err;
  if (!impl_->out.open(impl_->file.tempPath().string(), std::clamp(compression_level, 0, 9), err))
    throw std::runtime_error("cannot create rawlog " + path.string() + ": " + err);
}

RawlogWriter::~RawlogWriter() = default;

void RawlogWriter::write(const SensorEvent& e) {
  if (impl_->closed) throw std::logic_error("RawlogWriter::write after close");
  struct Conv {
    Impl& impl;
    CObservation::Ptr operator()(const LidarScan& s) const { return toObservation(s); }
    CObservation::Ptr operator()(const ImuSample& s) const { return toObservation(s); }
    CObservation::Ptr operator()(const GpsFix& f) const { return toObservation(f); }
    CObservation::Ptr operator()(const WheelOdom& w) const {
      return toObservation(w, impl.dead_reckoning, impl.last_wheel_utime);
    }
  };
  const CObservation::Ptr obs = std::visit(Conv{*impl_}, e);
  auto arch = mrpt::serialization::archiveFrom(impl_->out);
  arch << *obs;
  ++count_;
}

void RawlogWriter::close() {
  if (impl_->closed) return;
  impl_->out.close();
  impl_->file.commit();
  impl_->closed = true;
}

namespace {
/// Reads a gzip (or plain) file for MRPT's deserialiser and reports progress in compressed
/// bytes: CFileGZInputStream's position counts uncompressed bytes while its total counts
/// compressed ones, which makes a fraction meaningless.
class GzInput : public mrpt::io::CStream {
 public:
  explicit GzInput(const std::filesystem::path& p) : size_(std::filesystem::file_size(p)) {
    f_ = gzopen(p.c_str(), "rb");
    if (f_) gzbuffer(f_, 1 << 20);
  }
  ~GzInput() override {
    if (f_) gzclose(f_);
  }
  bool ok() const { return f_ != nullptr; }
  size_t Read(void* buf, size_t n) override {
    const int r = gzread(f_, buf, static_cast<unsigned>(n));
    if (r < 0) {
      int err = 0;
      throw std::runtime_error(std::string("gzip read error: ") + gzerror(f_, &err));
    }
    bytes_read_ += static_cast<uint64_t>(r);
    return static_cast<size_t>(r);
  }
  /// Whether a read met the end of the file.
  bool atEnd() const { return gzeof(f_) != 0; }
  /// Uncompressed bytes read so far.
  uint64_t bytesRead() const { return bytes_read_; }
  size_t Write(const void*, size_t) override { throw std::logic_error("GzInput is read-only"); }
  uint64_t Seek(int64_t, CStream::TSeekOrigin) override {
    throw std::logic_error("GzInput cannot seek");
  }
  uint64_t getTotalBytesCount() const override { return size_; }
  uint64_t getPosition() const override {
    const auto off = gzoffset(f_);
    return off < 0 ? 0 : static_cast<uint64_t>(off);
  }

 private:
  gzFile f_ = nullptr;
  uint64_t size_;
  uint64_t bytes_read_ = 0;
};
}  // namespace

struct RawlogReader::Impl {
  std::filesystem::path path;
  std::unique_ptr<GzInput> in_ptr;
  std::deque<CObservation::Ptr> pending;  ///< observations of a CSensoryFrame not yet returned
  bool eof = false;
  uint64_t max_record_bytes = 0;
  std::map<std::string, int64_t> unused;  ///< class name -> records skipped
  std::vector<InputDamage> damage;        ///< records stepped over (an unreadable observation)

  /// A record of a class the stack does not use: counted, named once.
  void skip(const std::string& class_name) {
    if (unused[class_name]++ == 0)
      GCSLAM_WARN("io", "rawlog " << path.string() << ": " << class_name
                                  << " records are not used by the stack, skipped (counted in status.json)");
  }
  DamagedInput damaged(int64_t record, uint64_t at, const std::string& what) const {
    return DamagedInput({path.string(),
                         "record " + std::to_string(record) + " (uncompressed byte " + std::to_string(at) + ")",
                         what});
  }
};

RawlogReader::RawlogReader(const std::filesystem::path& path, uint64_t max_record_bytes)
    : impl_(std::make_unique<Impl>()) {
  registerMrptClasses();
  impl_->path = path;
  impl_->max_record_bytes = max_record_bytes;
  if (!std::filesystem::exists(path))
    throw std::runtime_error("rawlog " + path.string() + " does not exist");
  impl_->in_ptr = std::make_unique<GzInput>(path);
  if (!impl_->in_ptr->ok())
    throw std::runtime_error("cannot open rawlog " + path.string() + ": " + std::strerror(errno));
}

RawlogReader::~RawlogReader() = default;

std::optional<SensorEvent> RawlogReader::next() {
  while (true) {
    if (impl_->pending.empty()) {
      if (impl_->eof) return std::nullopt;
      mrpt::serialization::CSerializable::Ptr obj;
      const uint64_t start = impl_->in_ptr->bytesRead();
      try {
        // MRPT sizes its vectors from counts in the file before reading them: a forged count
        // is refused here instead of allocated.
        AllocationCeiling ceiling(static_cast<size_t>(impl_->max_record_bytes));
        auto arch = mrpt::serialization::archiveFrom(*impl_->in_ptr);
        obj = arch.ReadObject();
      } catch (const mrpt::serialization::CExceptionEOF&) {
        impl_->eof = true;
        // The end of the file between records is its end; inside a record, a truncation.
        if (impl_->in_ptr->bytesRead() == start) return std::nullopt;
        throw impl_->damaged(record_, start, "truncated: the file ends inside this record");
      } catch (const std::bad_alloc&) {
        impl_->eof = true;
        throw impl_->damaged(record_, start,
                             "a size field asks for more than " +
                                 std::to_string(impl_->max_record_bytes >> 20) +
                                 " MB (runtime.max_record_mb): corrupt record");
      } catch (const std::exception& e) {
        // MRPT cannot find the next record after a bad one: the file is read up to here.
        impl_->eof = true;
        if (impl_->in_ptr->atEnd())
          throw impl_->damaged(record_, start, "truncated: the file ends inside this record");
        throw impl_->damaged(record_, start, "cannot deserialise: " + log::conciseMrptError(e.what()));
      }
      ++record_;
      if (auto sf = std::dynamic_pointer_cast<CSensoryFrame>(obj)) {
        for (const auto& o : *sf) impl_->pending.push_back(o);
      } else if (auto o = std::dynamic_pointer_cast<CObservation>(obj)) {
        impl_->pending.push_back(o);
      } else {
        ++skipped_;  // CActionCollection (the older layout's odometry actions) and the like
        impl_->skip(obj ? obj->GetRuntimeClass()->className : "null object");
      }
      continue;
    }
    CObservation::Ptr o = impl_->pending.front();
    impl_->pending.pop_front();
    if (!o) continue;
    std::optional<SensorEvent> ev;
    bool known = true;
    try {
      if (auto v = std::dynamic_pointer_cast<CObservationVelodyneScan>(o)) {
        ev = fromVelodyne(*v);
      } else if (auto imu = std::dynamic_pointer_cast<CObservationIMU>(o)) {
        ev = fromImu(*imu);
      } else if (auto gps = std::dynamic_pointer_cast<CObservationGPS>(o)) {
        ev = fromGps(*gps);
      } else if (auto od = std::dynamic_pointer_cast<CObservationOdometry>(o)) {
        ev = fromOdometry(*od);
      } else {
        known = false;
      }
    } catch (const std::exception& e) {
      // One unreadable observation costs itself only.
      impl_->damage.push_back({impl_->path.string(),
                               "record " + std::to_string(record_) + " (" +
                                   o->GetRuntimeClass()->className + ")",
                               log::conciseMrptError(e.what())});
      GCSLAM_WARN("io", impl_->damage.back().describe() << ", skipped");
      continue;
    }
    if (ev) return ev;
    ++skipped_;
    const std::string name = o->GetRuntimeClass()->className;
    impl_->skip(known ? name + " without usable content" : name);
  }
}

std::map<std::string, int64_t> RawlogReader::unused() const { return impl_->unused; }
std::vector<InputDamage> RawlogReader::damage() const { return impl_->damage; }

double RawlogReader::progress() const {
  const double total = static_cast<double>(impl_->in_ptr->getTotalBytesCount());
  if (total <= 0) return -1;
  return std::clamp(static_cast<double>(impl_->in_ptr->getPosition()) / total, 0.0, 1.0);
}

std::string RawlogReader::describe() const { return "rawlog " + impl_->path.string(); }

}  // namespace gcslam::io
