#include "gcslam/io/pointcloud.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "gcslam/common/time.hpp"

namespace gcslam::io {
namespace {

// Per-point time fields: integers are nanoseconds after the stamp, floats seconds after it,
// and a float above this is an absolute time [s] (Hesai's `timestamp`).
constexpr double kAbsoluteTimeAboveS = 1e6;
// Coordinates, intensities beyond this are damage (and beyond a float's range, undefined to
// convert); a ring index beyond int16; a point time further than this from the stamp [s].
constexpr double kMaxCoordinate = 1e6, kMaxRing = 32767, kMaxPointTimeS = 60;
bool plausible(double v) { return std::isfinite(v) && std::abs(v) <= kMaxCoordinate; }
// A GBAS (RTK) NavSatFix is fixed below this horizontal sigma, float below the second.
constexpr double kRtkFixedBelowSigmaM = 0.05, kRtkFloatBelowSigmaM = 0.5;

int fieldSize(uint8_t datatype) {
  switch (datatype) {
    case 1: case 2: return 1;
    case 3: case 4: return 2;
    case 5: case 6: case 7: return 4;
    case 8: return 8;
    default: return 0;
  }
}

const char* typeName(uint8_t datatype) {
  static const char* names[] = {"unknown", "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
  return datatype <= 8 ? names[datatype] : "unknown";
}

struct FieldReader {
  int offset = -1;
  uint8_t datatype = 0;
  bool valid() const { return offset >= 0; }
  double read(const uint8_t* p, bool big_endian) const {
    uint8_t b[8];
    const int size = fieldSize(datatype);
    std::memcpy(b, p + offset, size);
    if (big_endian) std::reverse(b, b + size);
    switch (datatype) {
      case 1: return static_cast<int8_t>(b[0]);
      case 2: return b[0];
      case 3: { int16_t v; std::memcpy(&v, b, 2); return v; }
      case 4: { uint16_t v; std::memcpy(&v, b, 2); return v; }
      case 5: { int32_t v; std::memcpy(&v, b, 4); return v; }
      case 6: { uint32_t v; std::memcpy(&v, b, 4); return v; }
      case 7: { float v; std::memcpy(&v, b, 4); return v; }
      case 8: { double v; std::memcpy(&v, b, 8); return v; }
      default: return std::numeric_limits<double>::quiet_NaN();
    }
  }
  bool isInteger() const { return datatype >= 1 && datatype <= 6; }
};

/// The first of `names` the cloud has. One that does not fit in point_step is refused: a reader
/// of it would read the next point's bytes (or past the data).
FieldReader findField(const CloudView& pc, std::initializer_list<const char*> names) {
  for (const char* n : names)
    for (const auto& f : pc.fields) {
      if (f.name != n || f.count < 1 || fieldSize(f.datatype) == 0) continue;
      if (uint64_t{f.offset} + fieldSize(f.datatype) > pc.point_step)
        throw std::runtime_error("field " + f.name + " (" + typeName(f.datatype) + " at offset " +
                                 std::to_string(f.offset) + ") does not fit in point_step " +
                                 std::to_string(pc.point_step));
      return FieldReader{static_cast<int>(f.offset), f.datatype};
    }
  return {};
}

}  // namespace

LidarScan scanFromCloud(const CloudView& pc, const Eigen::Isometry3d& T_body_lidar, CloudCounts* counts) {
  const uint64_t n = uint64_t{pc.width} * pc.height;
  if (pc.point_step == 0 && n > 0) throw std::runtime_error("point_step 0 with " + std::to_string(n) + " points");
  // Divided, not multiplied: width x height x point_step can pass 2^64.
  if (n > 0 && n > pc.size / pc.point_step)
    throw std::runtime_error("data size " + std::to_string(pc.size) + " smaller than width*height*point_step (" +
                             std::to_string(pc.width) + " x " + std::to_string(pc.height) + " x " +
                             std::to_string(pc.point_step) + ")");
  const FieldReader fx = findField(pc, {"x"}), fy = findField(pc, {"y"}), fz = findField(pc, {"z"});
  if (!fx.valid() || !fy.valid() || !fz.valid()) throw std::runtime_error("cloud without x, y, z fields");
  const FieldReader fi = findField(pc, {"intensity", "reflectivity"});
  const FieldReader fr = findField(pc, {"ring", "laser_id", "channel"});
  const FieldReader ft = findField(pc, {"time", "t", "timestamp", "offset_time"});
  // Each point's time relative to the stamp [s], kept relative so that a float field keeps
  // its digits (an absolute epoch time in double has only 0.2 us of them).
  std::vector<double> rel_t;
  LidarScan s;
  s.frame_id = pc.frame_id.empty() ? "lidar" : pc.frame_id;
  s.T_body_lidar = T_body_lidar;
  s.points.reserve(n);
  rel_t.reserve(n);
  int max_ring = -1;
  const bool be = pc.big_endian;
  const double stamp_s = utimeToSeconds(pc.stamp_utime);
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* p = pc.data + i * pc.point_step;
    LidarPoint q;
    const double x = fx.read(p, be), y = fy.read(p, be), z = fz.read(p, be);
    if (!plausible(x) || !plausible(y) || !plausible(z) || (x == 0 && y == 0 && z == 0)) {
      ++counts->dropped_points;
      continue;
    }
    q.x = static_cast<float>(x), q.y = static_cast<float>(y), q.z = static_cast<float>(z);
    const double intensity = fi.valid() ? fi.read(p, be) : 0.0;
    q.intensity = plausible(intensity) ? static_cast<float>(intensity) : 0.0f;
    const double ring = fr.valid() ? fr.read(p, be) : -1.0;
    q.ring = ring >= 0 && ring <= kMaxRing ? static_cast<int16_t>(ring) : int16_t{-1};
    max_ring = std::max<int>(max_ring, q.ring);
    double rel = 0;
    if (ft.valid()) {
      const double v = ft.read(p, be);
      if (!std::isfinite(v)) rel = 0;
      else if (ft.isInteger()) rel = v * 1e-9;
      else if (v > kAbsoluteTimeAboveS) rel = v - stamp_s;
      else rel = v;
      // A time a minute away from the stamp is not a point of this sweep's: clamped, so that
      // the arithmetic below stays in range (the scan's checks refuse such a sweep later).
      rel = std::clamp(rel, -kMaxPointTimeS, kMaxPointTimeS);
    }
    s.points.push_back(q);
    rel_t.push_back(rel);
  }
  counts->had_time = ft.valid();
  // The sweep starts at its earliest point (whole microseconds; the rest stays in the points).
  const double t0 = rel_t.empty() ? 0.0 : *std::min_element(rel_t.begin(), rel_t.end());
  const double t1 = rel_t.empty() ? 0.0 : *std::max_element(rel_t.begin(), rel_t.end());
  s.utime = pc.stamp_utime + static_cast<int64_t>(std::llround(t0 * 1e6));
  const double start = static_cast<double>(s.utime - pc.stamp_utime) * 1e-6;
  for (size_t i = 0; i < s.points.size(); ++i) s.points[i].t = static_cast<float>(std::max(0.0, rel_t[i] - start));
  s.sweep_duration = ft.valid() ? static_cast<float>(t1 - t0) : 0.0f;
  s.num_rings = max_ring + 1;
  return s;
}

FixType navSatFixType(int status, const Eigen::Matrix3d& cov_enu) {
  const double sigma_h = std::sqrt(std::max(0.0, 0.5 * (cov_enu(0, 0) + cov_enu(1, 1))));
  switch (status) {
    case 0: return FixType::Single;  // STATUS_FIX
    case 1: return FixType::Dgps;    // STATUS_SBAS_FIX
    case 2:                          // STATUS_GBAS_FIX
      return sigma_h > 0 && sigma_h < kRtkFixedBelowSigmaM  ? FixType::Fixed
             : sigma_h > 0 && sigma_h < kRtkFloatBelowSigmaM ? FixType::Float
                                                            : FixType::Dgps;
    default: return FixType::None;   // STATUS_NO_FIX (-1) and anything else
  }
}

std::optional<Eigen::Quaterniond> imuOrientation(double w, double x, double y, double z, double covariance0) {
  if (covariance0 == -1.0) return std::nullopt;
  const Eigen::Quaterniond q(w, x, y, z);
  if (!(q.norm() > 0.5) || !std::isfinite(q.norm())) return std::nullopt;
  return q.normalized();
}

}  // namespace gcslam::io
