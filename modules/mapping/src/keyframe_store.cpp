#include "gcslam/mapping/keyframe_store.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/checkpoint_writer.hpp"
#include "gcslam/common/fs.hpp"

namespace gcslam::mapping {
namespace fs = std::filesystem;

namespace {

// keyframe_<id>.bin, little-endian:
//   char[8] "GCSLKEYF", uint32 version, int64 id, int64 utime [us], uint64 n,
//   n x { float32 x, y, z [m], float32 intensity }, uint64 FNV-1a hash of the n points' bytes.
// Versions: 1 (first).
constexpr char kMagic[8] = {'G', 'C', 'S', 'L', 'K', 'E', 'Y', 'F'};
constexpr uint32_t kVersion = 1;

uint64_t fnv1a(const void* data, size_t n) {
  uint64_t h = 1469598103934665603ull;
  const auto* b = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

}  // namespace

KeyframeStore::KeyframeStore(StoreParams p) : p_(std::move(p)) {
  if (!p_.dir.empty()) fs::create_directories(p_.dir);
}

std::unique_ptr<KeyframeStore> KeyframeStore::open(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw std::runtime_error(dir.string() + ": no keyframe store (not a folder)");
  StoreParams p;
  p.dir = dir;
  p.memory_cap_bytes = 0;
  auto s = std::make_unique<KeyframeStore>(p);
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    long long id = -1;
    char tail = 0;
    if (std::sscanf(name.c_str(), "keyframe_%lld.bi%c", &id, &tail) != 2 || tail != 'n' || id < 0) continue;
    if (fileOf(dir, id) != e.path()) continue;
    s->slots_[id] = Slot{nullptr, true};
  }
  if (s->slots_.empty()) throw std::runtime_error(dir.string() + ": no keyframe_<id>.bin files");
  return s;
}

fs::path KeyframeStore::fileOf(const fs::path& dir, int64_t id) {
  char name[64];
  std::snprintf(name, sizeof name, "keyframe_%06lld.bin", static_cast<long long>(id));
  return dir / name;
}

void KeyframeStore::writeFile(const fs::path& path, const StoredKeyframe& kf) { writeFileAtomic(path, encode(kf)); }

std::string KeyframeStore::encode(const StoredKeyframe& kf) {
  ByteWriter w;
  w.putBytes(kMagic, sizeof kMagic);
  w.put(kVersion);
  w.put(kf.id);
  w.put(kf.utime);
  w.put(static_cast<uint64_t>(kf.points.size()));
  const size_t n_bytes = kf.points.size() * sizeof(Point);
  w.putBytes(kf.points.data(), n_bytes);
  w.put(fnv1a(kf.points.data(), n_bytes));
  return w.bytes();
}

StoredKeyframe KeyframeStore::readFile(const fs::path& path) {
  const std::string bytes = gcslam::readFile(path);
  ByteReader r(bytes, path.string());
  char magic[8];
  r.getBytes(magic, sizeof magic, "the magic");
  if (std::memcmp(magic, kMagic, sizeof kMagic) != 0) r.fail("not a GC-SLAM keyframe file (bad magic)");
  const auto version = r.get<uint32_t>("the version");
  if (version < 1 || version > kVersion)
    r.fail("version " + std::to_string(version) + " (this build reads 1 to " + std::to_string(kVersion) + ")");
  StoredKeyframe kf;
  kf.id = r.get<int64_t>("the id");
  kf.utime = r.get<int64_t>("the time");
  const auto n = r.get<uint64_t>("the point count");
  if (n > r.remaining() / sizeof(Point))
    r.fail("says " + std::to_string(n) + " points but holds at most " + std::to_string(r.remaining() / sizeof(Point)));
  kf.points.resize(static_cast<size_t>(n));
  const size_t start = r.position();
  r.getBytes(kf.points.data(), kf.points.size() * sizeof(Point), "the points");
  const auto hash = r.get<uint64_t>("the checksum");
  if (hash != fnv1a(kf.points.data(), kf.points.size() * sizeof(Point)))
    throw std::runtime_error(path.string() + ": bytes " + std::to_string(start) + " to " +
                             std::to_string(start + kf.points.size() * sizeof(Point)) +
                             ": the points do not match their checksum (corrupt)");
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the checksum");
  for (size_t i = 0; i < kf.points.size(); ++i) {
    const Point& q = kf.points[i];
    if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z) || !std::isfinite(q.intensity))
      throw std::runtime_error(path.string() + ": point " + std::to_string(i) + " is not finite");
  }
  if (fileOf(path.parent_path(), kf.id).filename() != path.filename())
    throw std::runtime_error(path.string() + ": holds keyframe " + std::to_string(kf.id) + ", not the one its name says");
  return kf;
}

void KeyframeStore::add(StoredKeyframe kf) {
  const int64_t id = kf.id;
  std::shared_ptr<const StoredKeyframe> cloud;
  checkpoint::Writer* writer = nullptr;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!slots_.empty() && kf.id <= slots_.rbegin()->first)
      throw std::invalid_argument("keyframe " + std::to_string(kf.id) + " after keyframe " +
                                  std::to_string(slots_.rbegin()->first) + ": ids must increase");
    bytes_ += kf.bytes();
    cloud = std::make_shared<const StoredKeyframe>(std::move(kf));
    slots_[id] = Slot{cloud, false, writer_ != nullptr};
    writer = writer_;
  }
  // Outside the lock: an inline writer (gcslam run) runs the job, and its completion, at once.
  if (writer) {
    writer->write(fileOf(p_.dir, id), encode(*cloud), checkpoint::Writer::Kind::Keep, [this, id] {
      std::lock_guard<std::mutex> lock(mutex_);
      if (const auto it = slots_.find(id); it != slots_.end()) {
        it->second.on_disk = true;
        it->second.writing = false;
      }
    });
  }
  std::lock_guard<std::mutex> lock(mutex_);
  spillBeyondCap();
}

void KeyframeStore::writeThrough(checkpoint::Writer* writer) {
  if (p_.dir.empty()) throw std::logic_error("a keyframe store without a folder cannot write through");
  std::lock_guard<std::mutex> lock(mutex_);
  writer_ = writer;
}

void KeyframeStore::adopt(int64_t id) {
  const fs::path file = fileOf(p_.dir, id);
  if (!fs::exists(file)) throw std::runtime_error(file.string() + ": missing");
  // Whole, checksum and all: a damaged file is refused now, not when a map needs it. The cloud
  // stays in memory as it did before the restart, within the cap.
  auto cloud = std::make_shared<const StoredKeyframe>(readFile(file));
  std::lock_guard<std::mutex> lock(mutex_);
  if (!slots_.empty() && id <= slots_.rbegin()->first)
    throw std::invalid_argument("keyframe " + std::to_string(id) + " after keyframe " +
                                std::to_string(slots_.rbegin()->first) + ": ids must increase");
  bytes_ += cloud->bytes();
  slots_[id] = Slot{std::move(cloud), true, false};
  spillBeyondCap();
}

void KeyframeStore::spillBeyondCap() {
  if (p_.dir.empty()) return;
  for (auto& [id, slot] : slots_) {
    if (bytes_ <= p_.memory_cap_bytes) return;
    if (!slot.cloud || slot.writing) continue;  // a cloud being written through stays until it is on disk
    if (!slot.on_disk) writeFile(fileOf(p_.dir, id), *slot.cloud);
    slot.on_disk = true;
    bytes_ -= slot.cloud->bytes();
    slot.cloud.reset();
  }
}

std::shared_ptr<const StoredKeyframe> KeyframeStore::get(int64_t id) const {
  fs::path file;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = slots_.find(id);
    if (it == slots_.end()) throw std::out_of_range("keyframe " + std::to_string(id) + " is not in the store");
    if (it->second.cloud) return it->second.cloud;
    file = fileOf(p_.dir, id);
  }
  auto kf = std::make_shared<const StoredKeyframe>(readFile(file));
  if (kf->id != id) throw std::runtime_error(file.string() + ": holds keyframe " + std::to_string(kf->id));
  return kf;
}

bool KeyframeStore::contains(int64_t id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return slots_.count(id) > 0;
}

std::vector<int64_t> KeyframeStore::ids() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<int64_t> out;
  out.reserve(slots_.size());
  for (const auto& s : slots_) out.push_back(s.first);
  return out;
}

size_t KeyframeStore::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return slots_.size();
}

size_t KeyframeStore::bytesInMemory() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return bytes_;
}

size_t KeyframeStore::spilled() const {
  std::lock_guard<std::mutex> lock(mutex_);
  size_t n = 0;
  for (const auto& s : slots_) n += s.second.cloud ? 0 : 1;
  return n;
}

void KeyframeStore::persistAll() {
  if (p_.dir.empty()) throw std::logic_error("the keyframe store has no folder to persist to");
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& [id, slot] : slots_) {
    if (slot.on_disk || !slot.cloud) continue;
    writeFile(fileOf(p_.dir, id), *slot.cloud);
    slot.on_disk = true;
  }
}

}  // namespace gcslam::mapping
