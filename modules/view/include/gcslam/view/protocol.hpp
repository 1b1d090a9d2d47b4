#pragma once
// The viewer's wire format: what the server sends a page over its WebSocket (and, concatenated,
// as GET /snapshot). Geometry travels as binary frames the page reads with typed arrays; the
// module statuses and the session's description as JSON text frames. Little-endian; every array
// starts at a multiple of 8 bytes from the frame's start. Layouts (after the 16-byte header
// `u32 magic "GCV1", u8 type, u8 layer, u16 0, u32 count, u32 0`; layer 0 but in a Chunk):
//   Chunk      i64 id, i64 utime, f64[7] T_map_chunk (x y z qw qx qy qz), f32[count*4] x y z i;
//              layer 0: this run's, 1: a saved map's or an earlier session's (drawn apart)
//   Keyframes  i64 ids[count], i64 utimes[count], f64[count*7] T_map_body (the optimised path)
//   Trajectory u32 which (0 odometry, 1 corrected pose), u32 first, i64 utimes[count],
//              f64[count*3] positions; the page keeps its first `first` points and appends these
//   Scan       i64 utime, f64[7] T_map_lidar, f32[count*4] x y z i (LiDAR frame)
//   Loops      i64 from[count], i64 to[count], i64 utimes[count] (keyframe ids)
//   Gps        u32 first, u32 aligned, f64 yaw, f64[3] t (map -> ENU: p_enu = Rz(yaw) p + t),
//              i64 utimes[count], f64[count*3] ENU, f32 sigma_h[count], u8 fix[count]
// Snapshot (GET /snapshot): frames one after another, each `u32 length, u8 text (0/1), 3 x u8 0`
// then the frame, padded with zeros to a multiple of 8.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "gcslam/common/messages.hpp"

namespace gcslam::view {

enum class FrameType : uint8_t { Chunk = 1, Keyframes = 2, Trajectory = 3, Scan = 4, Loops = 5, Gps = 6 };
enum class TrajectoryKind : uint32_t { Odometry = 0, Pose = 1 };

constexpr uint32_t kFrameMagic = 0x31564347;  // "GCV1" read as little-endian u32
constexpr size_t kHeaderBytes = 16;

/// One message to a page: binary geometry or JSON text.
struct Frame {
  std::string bytes;
  bool text = false;
};

struct PointXYZI {
  float x, y, z, intensity;  ///< [m] in the frame the message names, sensor units
};

struct ChunkData {
  int64_t id = 0;
  int64_t utime = 0;  ///< [us]
  Eigen::Isometry3d T_map_chunk = Eigen::Isometry3d::Identity();
  std::vector<PointXYZI> points;
  uint8_t layer = 0;  ///< 0: this run's; 1: a saved map's (--map) or an earlier session's (merged)
};

struct TrajectoryPoint {
  int64_t utime = 0;  ///< [us]
  Eigen::Vector3d p = Eigen::Vector3d::Zero();  ///< [m]
};

struct TrajectoryData {
  TrajectoryKind which = TrajectoryKind::Odometry;
  uint32_t first = 0;  ///< index of the first point sent
  std::vector<TrajectoryPoint> points;
};

struct ScanData {
  int64_t utime = 0;  ///< [us] sweep start
  Eigen::Isometry3d T_map_lidar = Eigen::Isometry3d::Identity();
  std::vector<PointXYZI> points;  ///< LiDAR frame
};

struct LoopEdge {
  int64_t from_id = 0, to_id = 0;
  int64_t utime = 0;  ///< [us]
};

struct GpsPoint {
  int64_t utime = 0;                               ///< [us]
  Eigen::Vector3d enu = Eigen::Vector3d::Zero();  ///< [m] east north up about the first fix
  float sigma_h = 0;                               ///< [m] horizontal 1-sigma
  uint8_t fix = 0;                                 ///< FixType
};

/// The map -> ENU alignment the page applies to the fixes: p_enu = Rz(yaw) p_map + t.
struct GpsAlignment {
  bool aligned = false;
  double yaw = 0;                               ///< [rad]
  Eigen::Vector3d t = Eigen::Vector3d::Zero();  ///< [m]
};

struct GpsData {
  uint32_t first = 0;
  GpsAlignment alignment;
  std::vector<GpsPoint> points;
};

Frame encodeChunk(const ChunkData& c);
Frame encodeKeyframes(const std::vector<KeyframePose>& k);
Frame encodeTrajectory(TrajectoryKind which, uint32_t first, const TrajectoryPoint* points, size_t n);
Frame encodeScan(const ScanData& s);
Frame encodeLoops(const std::vector<LoopEdge>& loops);
Frame encodeGps(uint32_t first, const GpsAlignment& a, const GpsPoint* points, size_t n);

/// The frame's type; throws std::runtime_error naming what is wrong with a damaged frame.
FrameType frameType(const std::string& bytes);
ChunkData decodeChunk(const std::string& bytes);
std::vector<KeyframePose> decodeKeyframes(const std::string& bytes);
TrajectoryData decodeTrajectory(const std::string& bytes);
ScanData decodeScan(const std::string& bytes);
std::vector<LoopEdge> decodeLoops(const std::string& bytes);
GpsData decodeGps(const std::string& bytes);

/// Frames in the snapshot layout, and back.
std::string packSnapshot(const std::vector<Frame>& frames);
std::vector<Frame> unpackSnapshot(const std::string& bytes);

}  // namespace gcslam::view
