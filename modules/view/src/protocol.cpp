#include "gcslam/view/protocol.hpp"

#include <cstring>
#include <stdexcept>

namespace gcslam::view {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the viewer's frames are little-endian");

class Writer {
 public:
  Writer(FrameType type, size_t count, size_t payload_bytes, uint8_t layer = 0) {
    out_.reserve(kHeaderBytes + payload_bytes);
    put<uint32_t>(kFrameMagic);
    put<uint8_t>(static_cast<uint8_t>(type));
    put<uint8_t>(layer);
    put<uint16_t>(0);
    put<uint32_t>(static_cast<uint32_t>(count));
    put<uint32_t>(0);
  }
  template <class T>
  void put(T v) {
    out_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void putBytes(const void* p, size_t n) { out_.append(static_cast<const char*>(p), n); }
  void putPose(const Eigen::Isometry3d& T) {
    const Eigen::Quaterniond q(T.rotation());
    for (double v : {T.translation().x(), T.translation().y(), T.translation().z(), q.w(), q.x(), q.y(), q.z()})
      put<double>(v);
  }
  void pad8() { out_.append((8 - out_.size() % 8) % 8, '\0'); }
  Frame finish() { return Frame{std::move(out_), false}; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(const std::string& bytes, FrameType expected) : b_(bytes) {
    if (frameType(bytes) != expected)
      throw std::runtime_error("view frame: type " + std::to_string(int(frameType(bytes))) + ", expected " +
                               std::to_string(int(expected)));
    pos_ = 5;
    layer_ = get<uint8_t>();
    pos_ = 8;
    count_ = get<uint32_t>();
    pos_ = kHeaderBytes;
  }
  uint32_t count() const { return count_; }
  uint8_t layer() const { return layer_; }
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  template <class T>
  void getArray(T* out, size_t n) {
    need(n * sizeof(T));
    std::memcpy(out, b_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
  }
  Eigen::Isometry3d getPose() {
    double v[7];
    getArray(v, 7);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    T.linear() = Eigen::Quaterniond(v[3], v[4], v[5], v[6]).normalized().toRotationMatrix();
    return T;
  }
  /// Refuses a count the frame's bytes cannot hold, before anything is allocated for it.
  void needItems(size_t bytes_each) const { need(size_t(count_) * bytes_each); }

 private:
  void need(size_t n) const {
    if (pos_ + n > b_.size())
      throw std::runtime_error("view frame: truncated (" + std::to_string(b_.size()) + " bytes, needs " +
                               std::to_string(pos_ + n) + ")");
  }
  const std::string& b_;
  size_t pos_ = 0;
  uint32_t count_ = 0;
  uint8_t layer_ = 0;
};

void putPoints(Writer& w, const std::vector<PointXYZI>& pts) {
  static_assert(sizeof(PointXYZI) == 16, "x y z intensity packed");
  w.putBytes(pts.data(), pts.size() * sizeof(PointXYZI));
}

std::vector<PointXYZI> getPoints(Reader& r) {
  r.needItems(sizeof(PointXYZI));
  std::vector<PointXYZI> pts(r.count());
  r.getArray(reinterpret_cast<float*>(pts.data()), pts.size() * 4);
  return pts;
}

}  // namespace

Frame encodeChunk(const ChunkData& c) {
  Writer w(FrameType::Chunk, c.points.size(), 72 + c.points.size() * 16, c.layer);
  w.put<int64_t>(c.id);
  w.put<int64_t>(c.utime);
  w.putPose(c.T_map_chunk);
  putPoints(w, c.points);
  return w.finish();
}

Frame encodeKeyframes(const std::vector<KeyframePose>& k) {
  Writer w(FrameType::Keyframes, k.size(), k.size() * 72);
  for (const auto& kf : k) w.put<int64_t>(kf.id);
  for (const auto& kf : k) w.put<int64_t>(kf.utime);
  for (const auto& kf : k) w.putPose(kf.T_map_body);
  return w.finish();
}

Frame encodeTrajectory(TrajectoryKind which, uint32_t first, const TrajectoryPoint* points, size_t n) {
  Writer w(FrameType::Trajectory, n, 8 + n * 32);
  w.put<uint32_t>(static_cast<uint32_t>(which));
  w.put<uint32_t>(first);
  for (size_t i = 0; i < n; ++i) w.put<int64_t>(points[i].utime);
  for (size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) w.put<double>(points[i].p[k]);
  return w.finish();
}

Frame encodeScan(const ScanData& s) {
  Writer w(FrameType::Scan, s.points.size(), 64 + s.points.size() * 16);
  w.put<int64_t>(s.utime);
  w.putPose(s.T_map_lidar);
  putPoints(w, s.points);
  return w.finish();
}

Frame encodeLoops(const std::vector<LoopEdge>& loops) {
  Writer w(FrameType::Loops, loops.size(), loops.size() * 24);
  for (const auto& l : loops) w.put<int64_t>(l.from_id);
  for (const auto& l : loops) w.put<int64_t>(l.to_id);
  for (const auto& l : loops) w.put<int64_t>(l.utime);
  return w.finish();
}

Frame encodeGps(uint32_t first, const GpsAlignment& a, const GpsPoint* points, size_t n) {
  Writer w(FrameType::Gps, n, 40 + n * 37 + 8);
  w.put<uint32_t>(first);
  w.put<uint32_t>(a.aligned ? 1 : 0);
  w.put<double>(a.yaw);
  for (int k = 0; k < 3; ++k) w.put<double>(a.t[k]);
  for (size_t i = 0; i < n; ++i) w.put<int64_t>(points[i].utime);
  for (size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) w.put<double>(points[i].enu[k]);
  for (size_t i = 0; i < n; ++i) w.put<float>(points[i].sigma_h);
  for (size_t i = 0; i < n; ++i) w.put<uint8_t>(points[i].fix);
  w.pad8();
  return w.finish();
}

FrameType frameType(const std::string& bytes) {
  if (bytes.size() < kHeaderBytes)
    throw std::runtime_error("view frame: " + std::to_string(bytes.size()) + " bytes, shorter than its header");
  uint32_t magic;
  std::memcpy(&magic, bytes.data(), 4);
  if (magic != kFrameMagic) throw std::runtime_error("view frame: bad magic (not GCV1)");
  const auto t = static_cast<uint8_t>(bytes[4]);
  if (t < 1 || t > 6) throw std::runtime_error("view frame: unknown type " + std::to_string(t));
  return static_cast<FrameType>(t);
}

ChunkData decodeChunk(const std::string& bytes) {
  Reader r(bytes, FrameType::Chunk);
  ChunkData c;
  c.layer = r.layer();
  c.id = r.get<int64_t>();
  c.utime = r.get<int64_t>();
  c.T_map_chunk = r.getPose();
  c.points = getPoints(r);
  return c;
}

std::vector<KeyframePose> decodeKeyframes(const std::string& bytes) {
  Reader r(bytes, FrameType::Keyframes);
  r.needItems(72);
  std::vector<KeyframePose> k(r.count());
  for (auto& kf : k) kf.id = r.get<int64_t>();
  for (auto& kf : k) kf.utime = r.get<int64_t>();
  for (auto& kf : k) kf.T_map_body = r.getPose();
  return k;
}

TrajectoryData decodeTrajectory(const std::string& bytes) {
  Reader r(bytes, FrameType::Trajectory);
  TrajectoryData t;
  const uint32_t which = r.get<uint32_t>();
  if (which > 1) throw std::runtime_error("view frame: unknown trajectory " + std::to_string(which));
  t.which = static_cast<TrajectoryKind>(which);
  t.first = r.get<uint32_t>();
  r.needItems(32);
  t.points.resize(r.count());
  for (auto& p : t.points) p.utime = r.get<int64_t>();
  for (auto& p : t.points) r.getArray(p.p.data(), 3);
  return t;
}

ScanData decodeScan(const std::string& bytes) {
  Reader r(bytes, FrameType::Scan);
  ScanData s;
  s.utime = r.get<int64_t>();
  s.T_map_lidar = r.getPose();
  s.points = getPoints(r);
  return s;
}

std::vector<LoopEdge> decodeLoops(const std::string& bytes) {
  Reader r(bytes, FrameType::Loops);
  r.needItems(24);
  std::vector<LoopEdge> l(r.count());
  for (auto& e : l) e.from_id = r.get<int64_t>();
  for (auto& e : l) e.to_id = r.get<int64_t>();
  for (auto& e : l) e.utime = r.get<int64_t>();
  return l;
}

GpsData decodeGps(const std::string& bytes) {
  Reader r(bytes, FrameType::Gps);
  GpsData g;
  g.first = r.get<uint32_t>();
  g.alignment.aligned = r.get<uint32_t>() != 0;
  g.alignment.yaw = r.get<double>();
  r.getArray(g.alignment.t.data(), 3);
  r.needItems(37);
  g.points.resize(r.count());
  for (auto& p : g.points) p.utime = r.get<int64_t>();
  for (auto& p : g.points) r.getArray(p.enu.data(), 3);
  for (auto& p : g.points) p.sigma_h = r.get<float>();
  for (auto& p : g.points) p.fix = r.get<uint8_t>();
  return g;
}

std::string packSnapshot(const std::vector<Frame>& frames) {
  std::string out;
  for (const auto& f : frames) {
    const auto n = static_cast<uint32_t>(f.bytes.size());
    out.append(reinterpret_cast<const char*>(&n), 4);
    out.push_back(f.text ? 1 : 0);
    out.append(3, '\0');
    out += f.bytes;
    out.append((8 - out.size() % 8) % 8, '\0');
  }
  return out;
}

std::vector<Frame> unpackSnapshot(const std::string& bytes) {
  std::vector<Frame> frames;
  size_t pos = 0;
  while (pos < bytes.size()) {
    if (pos + 8 > bytes.size()) throw std::runtime_error("view snapshot: truncated frame header at byte " + std::to_string(pos));
    uint32_t n;
    std::memcpy(&n, bytes.data() + pos, 4);
    const bool text = bytes[pos + 4] != 0;
    pos += 8;
    if (n > bytes.size() - pos)
      throw std::runtime_error("view snapshot: frame at byte " + std::to_string(pos - 8) + " of " + std::to_string(n) +
                               " bytes runs past the end");
    frames.push_back(Frame{bytes.substr(pos, n), text});
    pos += n;
    pos += (8 - pos % 8) % 8;
  }
  return frames;
}

}  // namespace gcslam::view
