#include "gcslam/io/kitti.hpp"

#include <lzma.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/elevation.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/common/time.hpp"

namespace gcslam::io {
namespace fs = std::filesystem;

namespace {

constexpr double kEarthRadius = 6378137.0;  // [m] WGS84 semi-major axis, as in the KITTI devkit
// GPS fixes from OXTS: pos_accuracy is the horizontal sigma (floored), the vertical one twice it.
constexpr double kMinPosAccuracyM = 0.01;
constexpr double kVerticalSigmaFactor = 2.0;
constexpr int kHdl64Rings = 64;
// Median elevation [deg] of each HDL-64E laser in KITTI drive 0013, ring 0 = lowest, measured
// from the sensor origin on scans where all 64 segments were found (spread about 0.2 deg).
constexpr double kHdl64ElevationDeg[kHdl64Rings] = {
    -23.6, -23.1, -22.6, -22.0, -21.5, -21.1, -20.6, -20.0, -19.5, -19.0, -18.5, -18.1, -17.6,
    -17.2, -16.6, -16.1, -15.5, -15.1, -14.6, -14.2, -13.6, -13.1, -12.6, -12.15, -11.7, -11.27,
    -10.76, -10.15, -9.68, -9.29, -8.82, -8.30, -7.65, -7.28, -7.01, -6.66, -6.32, -6.07, -5.76,
    -5.44, -5.10, -4.79, -4.49, -4.19, -3.90, -3.58, -3.33, -2.98, -2.71, -2.36, -2.04, -1.69,
    -1.34, -0.99, -0.69, -0.30, 0.05, 0.43, 0.71, 1.10, 1.41, 1.85, 2.14, 2.30};

std::vector<int64_t> readTimestamps(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("cannot open " + p.string());
  return parseKittiTimestamps(in, p.string());
}

Eigen::Isometry3d readImuToVelo(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("cannot open calibration " + p.string());
  return parseImuToVelo(in, p.string());
}

}  // namespace

std::vector<int64_t> parseKittiTimestamps(std::istream& in, const std::string& name) {
  std::vector<int64_t> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      out.push_back(parseDateTimeUtc(line));
    } catch (const std::exception& e) {
      throw std::runtime_error(name + ":" + std::to_string(n) + ": " + e.what());
    }
  }
  return out;
}

Eigen::Isometry3d parseImuToVelo(std::istream& in, const std::string& name) {
  std::string line;
  std::vector<double> R, T;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::string key;
    ss >> key;
    std::vector<double>* dst = key == "R:" ? &R : key == "T:" ? &T : nullptr;
    if (!dst) continue;
    for (double v; ss >> v;) dst->push_back(v);
  }
  if (R.size() != 9 || T.size() != 3)
    throw std::runtime_error(name + ": expected 'R:' with 9 and 'T:' with 3 numbers");
  Eigen::Isometry3d T_velo_imu = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d Rm;
  Rm << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
  if (const std::string bad = checkRotation(Rm, 1e-3); !bad.empty())
    throw std::runtime_error(name + ": R is not a rotation (" + bad + ")");
  if (!std::isfinite(T[0]) || !std::isfinite(T[1]) || !std::isfinite(T[2]) ||
      Eigen::Vector3d(T[0], T[1], T[2]).norm() > 100)
    throw std::runtime_error(name + ": T is not a plausible lever arm (non-finite or above 100 m)");
  T_velo_imu.linear() = Eigen::Quaterniond(Rm).normalized().toRotationMatrix();
  T_velo_imu.translation() = Eigen::Vector3d(T[0], T[1], T[2]);
  return T_velo_imu;
}

OxtsRecord parseOxtsRecord(std::istream& in, int64_t utime, const std::string& name) {
  OxtsRecord r;
  r.utime = utime;
  // strtod, not operator>>: "nan" and "inf" must read as numbers, for checkOxts to drop the
  // record instead of the drive failing.
  int k = 0;
  for (std::string token; k < OxtsRecord::kNumFields && in >> token; ++k) {
    char* end = nullptr;
    r.f[k] = std::strtod(token.c_str(), &end);
    if (end != token.c_str() + token.size())
      throw std::runtime_error(name + ": field " + std::to_string(k + 1) + " '" + token + "' is not a number");
  }
  if (k != OxtsRecord::kNumFields)
    throw std::runtime_error(name + ": expected 30 numbers, read " + std::to_string(k));
  return r;
}

std::vector<LidarPoint> parseKittiScan(const uint8_t* bytes, size_t size, const std::string& name) {
  if (size % 16 != 0)
    throw std::runtime_error(name + ": size " + std::to_string(size) +
                             " is not a multiple of 16 bytes (x y z reflectance float32)");
  std::vector<LidarPoint> points(size / 16);
  for (size_t k = 0; k < points.size(); ++k) {
    float v[4];
    std::memcpy(v, bytes + 16 * k, 16);
    points[k] = LidarPoint{v[0], v[1], v[2], v[3] * 255.0f, -1, 0.0f};
  }
  return points;
}

std::string checkOxts(const OxtsRecord& r) {
  for (int k = 0; k < OxtsRecord::kNumFields; ++k)
    if (!std::isfinite(r.f[k])) return "field " + std::to_string(k + 1) + " is not finite";
  if (std::abs(r.f[OxtsRecord::kLatDeg]) >= 89.9) return "latitude beyond +-89.9 deg";
  if (std::abs(r.f[OxtsRecord::kLonDeg]) > 180) return "longitude beyond +-180 deg";
  if (r.f[OxtsRecord::kAltM] < -1000 || r.f[OxtsRecord::kAltM] > 20000) return "altitude outside -1 to 20 km";
  return {};
}

namespace {

FixType fixFromOxtsPosMode(int mode) {
  // OXTS NCOM position modes: 3 SPS, 4 differential, 5 RTK float, 6 RTK integer, 7 WAAS,
  // 8 OmniSTAR, 9 OmniSTAR HP, 13-16 the post-processed variants of 3-6.
  switch (mode) {
    case 3: case 13: return FixType::Single;
    case 4: case 7: case 8: case 14: return FixType::Dgps;
    case 5: case 9: case 15: return FixType::Float;
    case 6: case 16: return FixType::Fixed;
    default: return FixType::None;
  }
}

}  // namespace

struct XzDecoder::Impl {
  std::mutex mutex;
  lzma_stream strm = LZMA_STREAM_INIT;
  ~Impl() { lzma_end(&strm); }
};

XzDecoder::XzDecoder() : impl_(std::make_unique<Impl>()) {}
XzDecoder::~XzDecoder() = default;

std::vector<uint8_t> XzDecoder::decode(const fs::path& path) {
  const std::string in = readFile(path);
  std::lock_guard<std::mutex> lock(impl_->mutex);
  lzma_stream& strm = impl_->strm;
  // Initialised again on the same stream: liblzma reuses the decoder and its dictionary.
  if (lzma_stream_decoder(&strm, UINT64_MAX, 0) != LZMA_OK)
    throw std::runtime_error("cannot initialise the xz decoder for " + path.string());
  std::vector<uint8_t> out(in.size() * 3 + 4096);
  strm.next_in = reinterpret_cast<const uint8_t*>(in.data());
  strm.avail_in = in.size();
  strm.next_out = out.data();
  strm.avail_out = out.size();
  while (true) {
    const lzma_ret ret = lzma_code(&strm, LZMA_FINISH);
    if (ret == LZMA_STREAM_END) break;
    if (ret != LZMA_OK && ret != LZMA_BUF_ERROR)
      throw std::runtime_error(path.string() + ": corrupt xz data (lzma error " + std::to_string(static_cast<int>(ret)) +
                               ")");
    if (strm.avail_out == 0) {
      const size_t done = out.size();
      out.resize(done * 2);
      strm.next_out = out.data() + done;
      strm.avail_out = out.size() - done;
    } else if (ret == LZMA_BUF_ERROR) {
      throw std::runtime_error(path.string() + ": truncated xz file");
    }
  }
  out.resize(static_cast<size_t>(strm.total_out));
  return out;
}

std::vector<uint8_t> readXzFile(const fs::path& path) { return XzDecoder().decode(path); }

namespace {

// The ring cut (kittiPointTimesAndRings): consecutive points that jump in elevation by more
// than a quarter of the HDL-64E's ~0.4 deg spacing while barely moving in azimuth, in a
// histogram of kRingCutBins azimuth bins.
constexpr int kRingCutBins = 720;
constexpr float kRingJumpElevationRad = 0.1f * static_cast<float>(M_PI) / 180.0f;
constexpr float kRingJumpMaxAzimuthStepRad = 0.02f;

bool isRingJump(const std::vector<float>& az, const std::vector<float>& el, size_t i) {
  float daz = az[i] - az[i - 1];
  if (daz < -M_PI) daz += 2 * M_PI;
  return std::abs(el[i] - el[i - 1]) > kRingJumpElevationRad && daz >= 0 && daz < kRingJumpMaxAzimuthStepRad;
}

/// The azimuth [rad] where KITTI cut every laser's points. Near objects also make elevation
/// jumps, but at scattered azimuths; the cut shows as the histogram's peak. Each ring's first
/// point lies just past the cut and the previous ring's last point just before it: threshold at
/// the smallest jump azimuth in the peak bin and its neighbours.
double ringCutAzimuth(const std::vector<float>& az, const std::vector<float>& el) {
  std::vector<int> hist(kRingCutBins, 0);
  for (size_t i = 1; i < az.size(); ++i)
    if (isRingJump(az, el, i))
      ++hist[std::clamp(static_cast<int>((az[i] + M_PI) / (2 * M_PI) * kRingCutBins), 0, kRingCutBins - 1)];
  const int peak = static_cast<int>(std::max_element(hist.begin(), hist.end()) - hist.begin());
  const double bin_w = 2 * M_PI / kRingCutBins;
  double cut = (peak + 2) * bin_w - M_PI;
  for (size_t i = 1; i < az.size(); ++i)
    if (isRingJump(az, el, i) && std::abs(az[i] - ((peak + 0.5) * bin_w - M_PI)) <= 1.5 * bin_w)
      cut = std::min<double>(cut, az[i]);
  return cut;
}

/// Ring index in storage order (0 = the first laser stored): the unwrapped azimuth passing
/// cut + 2 pi k. Returns the last index reached.
int ringsInStorageOrder(std::vector<LidarPoint>& pts, const std::vector<float>& az, double cut) {
  double unwrapped = az[0];
  double prev = az[0];
  double next_cut = cut;
  while (next_cut <= unwrapped) next_cut += 2 * M_PI;
  int ring_in_order = 0;
  pts[0].ring = 0;
  for (size_t i = 1; i < pts.size(); ++i) {
    double d = az[i] - prev;
    if (d < -M_PI) d += 2 * M_PI;
    if (d > M_PI) d -= 2 * M_PI;
    prev = az[i];
    unwrapped += d;
    while (unwrapped >= next_cut) {
      ++ring_in_order;
      next_cut += 2 * M_PI;
    }
    pts[i].ring = static_cast<int16_t>(std::min(ring_in_order, kHdl64Rings - 1));
  }
  return ring_in_order;
}

/// A scan may lack whole lasers (no returns, occlusion), so the `segments` found are matched
/// to lasers by elevation: the number of missing lasers at the top that best fits
/// kHdl64ElevationDeg.
int missingTopLasers(const std::vector<LidarPoint>& pts, const std::vector<float>& el, int segments) {
  if (segments >= kHdl64Rings) return 0;
  std::vector<std::vector<float>> seg_el(segments);
  for (size_t i = 0; i < pts.size(); ++i) seg_el[pts[i].ring].push_back(el[i]);
  std::vector<double> med(segments, 0);
  for (int j = 0; j < segments; ++j) {
    auto& v = seg_el[j];
    if (v.empty()) continue;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    med[j] = v[v.size() / 2] * 180.0 / M_PI;
  }
  int missing_top = 0;
  double best = std::numeric_limits<double>::max();
  for (int k = 0; k <= kHdl64Rings - segments; ++k) {
    double cost = 0;
    for (int j = 0; j < segments; ++j)
      if (!seg_el[j].empty()) cost += std::abs(med[j] - kHdl64ElevationDeg[kHdl64Rings - 1 - j - k]);
    if (cost < best) {
      best = cost;
      missing_top = k;
    }
  }
  return missing_top;
}

}  // namespace

void kittiPointTimesAndRings(std::vector<LidarPoint>& points, float sweep_duration) {
  const size_t n = points.size();
  if (n == 0) return;
  std::vector<float> az(n), el(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& p = points[i];
    az[i] = std::atan2(p.y, p.x);
    el[i] = std::atan2(p.z, std::hypot(p.x, p.y));
    // Equation: fraction of the clockwise sweep that starts facing backwards (az = +-pi).
    double frac = (M_PI - az[i]) / (2.0 * M_PI);
    points[i].t = static_cast<float>(std::clamp(frac, 0.0, 1.0) * sweep_duration);
  }
  const int last_ring = ringsInStorageOrder(points, az, ringCutAzimuth(az, el));
  // KITTI stores the top laser first; our ring 0 is the lowest beam.
  const int missing_top = missingTopLasers(points, el, std::min(last_ring + 1, kHdl64Rings));
  for (auto& p : points) p.ring = static_cast<int16_t>(kHdl64Rings - 1 - missing_top - p.ring);
}

KittiDrive::KittiDrive(const fs::path& drive_dir, double vertical_correction_deg)
    : dir_(drive_dir), vertical_correction_rad_(vertical_correction_deg * M_PI / 180.0) {
  if (!fs::is_directory(dir_))
    throw std::runtime_error("KITTI drive " + dir_.string() + " is not a directory");
  const fs::path velo = dir_ / "velodyne_points";
  const fs::path data = velo / "data";
  if (!fs::is_directory(data))
    throw std::runtime_error("KITTI drive " + dir_.string() + ": no velodyne_points/data folder");
  for (const auto& e : fs::directory_iterator(data)) {
    const std::string name = e.path().filename().string();
    if (name.size() > 4 && (name.substr(name.size() - 4) == ".bin" ||
                            (name.size() > 7 && name.substr(name.size() - 7) == ".bin.xz")))
      scan_files_.push_back(e.path());
  }
  std::sort(scan_files_.begin(), scan_files_.end());
  if (scan_files_.empty())
    throw std::runtime_error(data.string() + ": no .bin or .bin.xz scans");

  const auto mid = readTimestamps(velo / "timestamps.txt");
  std::vector<int64_t> start, end;
  if (fs::exists(velo / "timestamps_start.txt") && fs::exists(velo / "timestamps_end.txt")) {
    start = readTimestamps(velo / "timestamps_start.txt");
    end = readTimestamps(velo / "timestamps_end.txt");
  } else {
    for (int64_t t : mid) {
      start.push_back(t - 50000);
      end.push_back(t + 50000);
    }
  }
  if (start.size() != end.size())
    throw std::runtime_error(velo.string() + ": " + std::to_string(start.size()) + " start but " +
                             std::to_string(end.size()) + " end timestamps");
  matchScansToTimestamps(velo, start, end);
  for (size_t i = 0; i < scan_start_.size(); ++i)
    if (scan_end_[i] <= scan_start_[i] || scan_end_[i] - scan_start_[i] > 1'000'000)
      throw std::runtime_error(velo.string() + ": scan " + std::to_string(i) +
                               " has end time not 0-1 s after its start");

  const fs::path ox = dir_ / "oxts";
  if (fs::is_directory(ox / "data")) {
    const auto ts = readTimestamps(ox / "timestamps.txt");
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(ox / "data"))
      if (e.path().extension() == ".txt") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (files.size() != ts.size())
      throw std::runtime_error(ox.string() + ": " + std::to_string(files.size()) +
                               " records but " + std::to_string(ts.size()) + " timestamps");
    for (size_t i = 0; i < files.size(); ++i) {
      std::ifstream in(files[i]);
      const OxtsRecord r = parseOxtsRecord(in, ts[i], files[i].string());
      // A record that cannot be a pose on Earth (the reference's Mercator projection is
      // infinite at the poles) is dropped alone, with its IMU sample and GPS fix.
      const std::string bad = checkOxts(r);
      if (!bad.empty()) {
        oxts_damage_.push_back({files[i].string(), "OXTS record " + std::to_string(i), bad + ", dropped"});
        continue;
      }
      oxts_.push_back(r);
    }
  }

  // calib_imu_to_velo.txt sits in the date folder (one level up), or beside the drive's data.
  fs::path calib = dir_.parent_path() / "calib_imu_to_velo.txt";
  if (!fs::exists(calib)) calib = dir_ / "calib_imu_to_velo.txt";
  if (!fs::exists(calib))
    throw std::runtime_error("KITTI drive " + dir_.string() +
                             ": calib_imu_to_velo.txt not found in it or its parent folder");
  T_body_lidar_ = readImuToVelo(calib).inverse();
}

void KittiDrive::matchScansToTimestamps(const fs::path& velo, const std::vector<int64_t>& start,
                                        const std::vector<int64_t>& end) {
  if (scan_files_.size() == start.size()) {
    scan_start_ = start;
    scan_end_ = end;
    return;
  }
  // Files missing from the drive: the rest are matched to their timestamps by the index in
  // their names (0000000042.bin.xz is line 42), and each run of missing ones is damage.
  if (scan_files_.size() > start.size())
    throw std::runtime_error(velo.string() + ": " + std::to_string(scan_files_.size()) + " scans but only " +
                             std::to_string(start.size()) + " timestamps");
  std::vector<bool> present(start.size(), false);
  for (const auto& f : scan_files_) {
    const std::string stem = f.filename().string().substr(0, f.filename().string().find('.'));
    size_t used = 0;
    long long index = -1;
    try {
      index = std::stoll(stem, &used);
    } catch (const std::exception&) {
    }
    if (stem.empty() || used != stem.size() || index < 0 || index >= static_cast<long long>(start.size()))
      throw std::runtime_error(f.string() + ": scans are missing from the drive, and this one's name is not the index of "
                               "a timestamp (0 to " + std::to_string(start.size() - 1) + ")");
    present[static_cast<size_t>(index)] = true;
    scan_start_.push_back(start[static_cast<size_t>(index)]);
    scan_end_.push_back(end[static_cast<size_t>(index)]);
  }
  for (size_t i = 0; i < present.size();) {
    if (present[i]) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < present.size() && !present[j]) ++j;
    const std::string which = j - i == 1 ? "scan " + std::to_string(i)
                                         : "scans " + std::to_string(i) + " to " + std::to_string(j - 1);
    scan_damage_.push_back({(velo / "data").string(), which,
                            "missing: its timestamp is skipped, the drive has a gap there"});
    i = j;
  }
}

LidarScan KittiDrive::readScan(size_t i) const {
  const fs::path& p = scan_files_.at(i);
  std::vector<uint8_t> bytes;
  if (p.extension() == ".xz") {
    bytes = xz_->decode(p);
  } else {
    const std::string s = readFile(p);
    bytes.assign(s.begin(), s.end());
  }
  LidarScan s;
  s.utime = scan_start_[i];
  s.frame_id = "velodyne";
  s.sweep_duration = static_cast<float>(utimeToSeconds(scan_end_[i] - scan_start_[i]));
  s.num_rings = kHdl64Rings;
  s.T_body_lidar = T_body_lidar_;
  s.points = parseKittiScan(bytes.data(), bytes.size(), p.string());
  // Non-finite points would break the ring assignment of their neighbours (their azimuth is
  // NaN): they are set aside and appended unchanged, for the input validation to drop and count.
  auto bad = std::stable_partition(s.points.begin(), s.points.end(), [](const LidarPoint& p) {
    return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && std::isfinite(p.intensity);
  });
  std::vector<LidarPoint> set_aside(bad, s.points.end());
  s.points.erase(bad, s.points.end());
  kittiPointTimesAndRings(s.points, s.sweep_duration);
  raiseElevation(s.points, vertical_correction_rad_);
  s.points.insert(s.points.end(), set_aside.begin(), set_aside.end());
  return s;
}

ImuSample KittiDrive::imu(size_t i) const {
  const auto& r = oxts_.at(i);
  ImuSample s;
  s.utime = r.utime;
  s.frame_id = "body";
  s.specific_force = r.specificForceBody();
  s.angular_velocity = r.angularVelocityBody();
  s.q_world_body = Eigen::Quaterniond(r.attitude());
  return s;
}

GpsFix KittiDrive::gps(size_t i) const {
  const auto& r = oxts_.at(i);
  GpsFix f;
  f.utime = r.utime;
  f.frame_id = "gps";
  f.latitude_deg = r.f[OxtsRecord::kLatDeg];
  f.longitude_deg = r.f[OxtsRecord::kLonDeg];
  f.altitude_m = r.f[OxtsRecord::kAltM];
  f.fix_type = fixFromOxtsPosMode(static_cast<int>(r.f[OxtsRecord::kPosMode]));
  f.num_satellites = static_cast<int>(r.f[OxtsRecord::kNumSats]);
  const double sh = std::max(r.f[OxtsRecord::kPosAccuracy], kMinPosAccuracyM), sv = kVerticalSigmaFactor * sh;
  f.cov_enu = Eigen::Vector3d(sh * sh, sh * sh, sv * sv).asDiagonal();
  return f;
}

std::vector<StampedPose> KittiDrive::referenceTrajectory() const {
  std::vector<StampedPose> out;
  if (oxts_.empty()) return out;
  const double scale = std::cos(oxts_[0].f[OxtsRecord::kLatDeg] * M_PI / 180.0);
  Eigen::Vector3d origin;
  for (size_t i = 0; i < oxts_.size(); ++i) {
    const auto& r = oxts_[i];
    const double lat = r.f[OxtsRecord::kLatDeg], lon = r.f[OxtsRecord::kLonDeg];
    const Eigen::Vector3d t(scale * kEarthRadius * lon * M_PI / 180.0,
                            scale * kEarthRadius * std::log(std::tan((90.0 + lat) * M_PI / 360.0)),
                            r.f[OxtsRecord::kAltM]);
    if (i == 0) origin = t;
    StampedPose p;
    p.utime = r.utime;
    p.T.linear() = r.attitude();
    p.T.translation() = t - origin;
    out.push_back(p);
  }
  return out;
}

std::vector<StampedPose> KittiDrive::velocityTrack() const {
  std::vector<StampedPose> out = referenceTrajectory();
  auto v = [&](size_t i) { return oxts_[i].velocityEnu(); };
  for (size_t i = 1; i < out.size(); ++i) {
    const double dt = utimeToSeconds(oxts_[i].utime - oxts_[i - 1].utime);
    out[i].T.translation() = out[i - 1].T.translation() + 0.5 * (v(i - 1) + v(i)) * dt;
  }
  return out;
}

KittiSource::KittiSource(const fs::path& drive_dir, double vertical_correction_deg)
    : drive_(drive_dir, vertical_correction_deg) {
  for (size_t i = 0; i < drive_.numScans(); ++i)
    order_.push_back({drive_.scanStartUtime(i), 0, i});
  damage_ = drive_.scanDamage();
  damage_.insert(damage_.end(), drive_.oxtsDamage().begin(), drive_.oxtsDamage().end());
  for (size_t i = 0; i < drive_.oxts().size(); ++i) {
    order_.push_back({drive_.oxts()[i].utime, 1, i});
    order_.push_back({drive_.oxts()[i].utime, 2, i});
  }
  // At equal times: IMU, then GPS, then the scan (a scan sees the IMU up to its start).
  auto rank = [](int kind) { return kind == 1 ? 0 : kind == 2 ? 1 : 2; };
  std::stable_sort(order_.begin(), order_.end(), [&](const Item& a, const Item& b) {
    return a.utime != b.utime ? a.utime < b.utime : rank(a.kind) < rank(b.kind);
  });
  prefetchFrom(0);
}

void KittiSource::prefetchFrom(size_t pos) {
  for (size_t k = pos; k < order_.size(); ++k) {
    if (order_[k].kind != 0) continue;
    const size_t index = order_[k].index;
    prefetched_index_ = index;
    prefetch_ = std::async(std::launch::async, [this, index] { return drive_.readScan(index); });
    return;
  }
  prefetched_index_ = SIZE_MAX;
}

std::optional<SensorEvent> KittiSource::next() {
  while (pos_ < order_.size()) {
    const Item it = order_[pos_++];
    switch (it.kind) {
      case 0: {
        // A scan file that cannot be read costs that scan only.
        try {
          LidarScan scan = it.index == prefetched_index_ && prefetch_.valid() ? prefetch_.get()
                                                                              : drive_.readScan(it.index);
          prefetchFrom(pos_);
          return scan;
        } catch (const std::exception& e) {
          damage_.push_back({drive_.scanFile(it.index).string(), "scan " + std::to_string(it.index), e.what()});
          prefetchFrom(pos_);
          continue;
        }
      }
      case 1: return drive_.imu(it.index);
      default: return drive_.gps(it.index);
    }
  }
  return std::nullopt;
}

StampedPose interpolatePose(const std::vector<StampedPose>& traj, int64_t utime) {
  if (traj.empty()) throw std::invalid_argument("interpolatePose: empty trajectory");
  if (traj.size() == 1) return {utime, traj.front().T};
  auto it = std::lower_bound(traj.begin(), traj.end(), utime,
                             [](const StampedPose& p, int64_t t) { return p.utime < t; });
  // The pair around `utime`, or the first or last pair when it lies outside (extrapolated by
  // at most one of that pair's intervals, constant velocity; clamped beyond).
  const auto b = it == traj.begin() ? traj.begin() + 1 : it == traj.end() ? traj.end() - 1 : it;
  const auto a = b - 1;
  const double span = static_cast<double>(b->utime - a->utime);
  double f = span > 0 ? static_cast<double>(utime - a->utime) / span : 0.0;
  f = std::clamp(f, -1.0, 2.0);
  StampedPose out;
  out.utime = utime;
  out.T.translation() = (1 - f) * a->T.translation() + f * b->T.translation();
  const Eigen::AngleAxisd d(a->T.linear().transpose() * b->T.linear());
  out.T.linear() = a->T.linear() * Eigen::AngleAxisd(f * d.angle(), d.axis()).toRotationMatrix();
  return out;
}

std::vector<StampedPose> KittiSource::atScanStarts(const std::vector<StampedPose>& traj) const {
  std::vector<StampedPose> out;
  if (traj.empty()) return out;
  for (size_t i = 0; i < drive_.numScans(); ++i) out.push_back(interpolatePose(traj, drive_.scanStartUtime(i)));
  return out;
}

std::optional<std::vector<StampedPose>> KittiSource::groundTruth() const {
  auto out = atScanStarts(drive_.referenceTrajectory());
  if (out.empty()) return std::nullopt;
  return out;
}

std::vector<StampedPose> KittiSource::velocityReference() const { return atScanStarts(drive_.velocityTrack()); }

double KittiSource::progress() const {
  return order_.empty() ? 1.0 : static_cast<double>(pos_) / order_.size();
}

std::string KittiSource::describe() const { return "KITTI drive " + drive_.dir().string(); }

}  // namespace gcslam::io
