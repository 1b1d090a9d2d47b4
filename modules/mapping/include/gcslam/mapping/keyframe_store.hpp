#pragma once
// The keyframe store: every keyframe's de-skewed cloud (body frame) by id. Beyond a memory cap
// the oldest clouds are spilled to DIR/keyframes/ (one versioned file each, written atomically)
// and read back when a map needs them; at the end of a run every keyframe is on disk, so a
// finished run's map can be re-exported (gcslam map). Thread-safe: the OctoMap's rebuild worker
// reads while the node adds.
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

namespace gcslam::checkpoint {
class Writer;
}

namespace gcslam::mapping {

struct Point {
  float x, y, z, intensity;  ///< [m] body frame, sensor units
};

struct StoredKeyframe {
  int64_t id = 0;
  int64_t utime = 0;  ///< [us]
  std::vector<Point> points;
  size_t bytes() const { return sizeof(StoredKeyframe) + points.size() * sizeof(Point); }
};

struct StoreParams {
  size_t memory_cap_bytes = size_t(128) << 20;  ///< clouds kept in memory before spilling
  std::filesystem::path dir;                    ///< DIR/keyframes; empty: never spill, never persist
};

class KeyframeStore {
 public:
  explicit KeyframeStore(StoreParams p);
  /// Opens a finished run's store (every file of `dir`) read-only, nothing in memory.
  static std::unique_ptr<KeyframeStore> open(const std::filesystem::path& dir);

  /// Adds a keyframe; ids must increase. Spills the oldest in-memory clouds beyond the cap.
  void add(StoredKeyframe kf);
  /// The keyframe, from memory or read back from its file. Throws if unknown or unreadable.
  std::shared_ptr<const StoredKeyframe> get(int64_t id) const;
  bool contains(int64_t id) const;
  std::vector<int64_t> ids() const;
  size_t size() const;
  size_t bytesInMemory() const;
  size_t spilled() const;  ///< keyframes whose cloud is only on disk
  /// Writes every keyframe still only in memory to the store's folder (end of a run).
  void persistAll();
  /// From now on every added keyframe's file is written at once, by `writer` (a live module's
  /// checkpoint: its thread), not only when memory overflows. `writer` outlives the store's use.
  void writeThrough(checkpoint::Writer* writer);
  /// A keyframe already on disk in the store's folder (a resumed module): its file is checked
  /// (read whole) and its cloud kept in memory within the cap, as add() keeps it (the oldest
  /// spilled beyond). Throws naming the file.
  void adopt(int64_t id);
  const std::filesystem::path& dir() const { return p_.dir; }

  /// The file of keyframe `id` in `dir`.
  static std::filesystem::path fileOf(const std::filesystem::path& dir, int64_t id);
  static void writeFile(const std::filesystem::path& path, const StoredKeyframe& kf);
  /// The bytes of a keyframe file.
  static std::string encode(const StoredKeyframe& kf);
  /// Reads one keyframe file; errors name the file and the byte offset.
  static StoredKeyframe readFile(const std::filesystem::path& path);

 private:
  struct Slot {
    std::shared_ptr<const StoredKeyframe> cloud;  ///< null once spilled
    bool on_disk = false;
    bool writing = false;  ///< queued on the write-through writer, not on disk yet
  };
  void spillBeyondCap();  ///< with mutex_ held
  StoreParams p_;
  mutable std::mutex mutex_;
  std::map<int64_t, Slot> slots_;
  size_t bytes_ = 0;
  checkpoint::Writer* writer_ = nullptr;
};

}  // namespace gcslam::mapping
