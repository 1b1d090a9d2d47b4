#pragma once
// The storage files of a ROS 2 bag, one reader per format (ros2_sqlite.cpp, ros2_mcap.cpp),
// behind one interface for Ros2Bag (ros2bag.cpp).
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gcslam/common/validate.hpp"

namespace gcslam::io::ros2 {

struct StorageTopic {
  uint32_t id = 0;  ///< the file's own id (sqlite3 topics.id, MCAP channel id)
  std::string name, type, serialization = "cdr";
  int64_t messages = -1;  ///< -1: the file does not say
};

struct RawMessage {
  uint32_t topic_id = 0;
  int64_t log_time_ns = 0;
  std::string_view data;  ///< valid until the next call of next()
  std::string where;
};

class Storage {
 public:
  virtual ~Storage() = default;
  /// The topics known so far (all of them once opened, but an MCAP channel may come later).
  virtual const std::vector<StorageTopic>& topics() const = 0;
  /// The next message, or nullopt at the end of the file (or at damage that ends it). Damage is
  /// appended to `damage`.
  virtual std::optional<RawMessage> next(std::vector<InputDamage>* damage) = 0;
  virtual double progress() const = 0;
  /// A line for --list ("sqlite3 schema 4", "MCAP, 12 zstd chunks").
  virtual std::string describe() const = 0;
};

/// `shown` names the file in every message (the bag's own name of a decompressed file).
std::unique_ptr<Storage> openSqlite(const std::filesystem::path& file, const std::string& shown, uint64_t max_bytes);
std::unique_ptr<Storage> openMcap(const std::filesystem::path& file, const std::string& shown, uint64_t max_bytes);

/// zstd: one frame in memory (a message of a `compression_mode: message` bag), its content
/// size checked against `max_bytes` before it is allocated; throws std::runtime_error.
std::string zstdDecompress(std::string_view frame, uint64_t max_bytes);
/// zstd: a whole file to `to`, streamed (a `compression_mode: file` bag).
void zstdDecompressFile(const std::filesystem::path& from, const std::filesystem::path& to);

}  // namespace gcslam::io::ros2
