#pragma once
// ROS 2 bags without ROS 2 (docs/DECISIONS.md 83): a bag folder (metadata.yaml and its files in
// its order), its metadata.yaml, or one storage file, told apart by content:
// - sqlite3 (`.db3`, Debian's libsqlite3): the `topics` and `messages` tables, read in
//   timestamp order; schema versions 1 to 4 (metadata.yaml versions 1 to 9), newer refused by
//   name.
// - MCAP (`.mcap`): chunked or not, zstd, lz4 or uncompressed chunks (each chunk's CRC checked),
//   with or without the summary section and message indexes (the data section is read in
//   order; the summary only lists the topics up front); a file cut short is read to its last
//   intact record.
// - bag-level compression (metadata `compression_format: zstd`): `compression_mode: file`
//   (each storage file zstd-compressed, decompressed to a temporary file beside nothing else
//   and removed after) or `message` (each message's data a zstd frame).
// Every length is checked against what holds it and against `max_record_bytes` before
// anything is allocated.
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gcslam/common/types.hpp"
#include "gcslam/io/event_source.hpp"
#include "gcslam/io/reorder.hpp"
#include "gcslam/io/rosbag.hpp"

namespace gcslam::io {

/// What a path holds, by its content.
enum class BagKind { None, Ros1, Ros2 };
BagKind bagKind(const std::filesystem::path& path);

/// One message of a ROS 2 bag, its data valid until the next call of Ros2Bag::next().
struct BagMessage {
  size_t topic = 0;           ///< index into Ros2Bag::topics()
  int64_t log_time_ns = 0;    ///< when the recorder received it
  std::string_view data;      ///< CDR, decompressed
  std::string where;          ///< "FILE, row 12" or "FILE, byte 4096": for errors
};

class Ros2Bag {
 public:
  /// Opens the bag (folder, metadata.yaml or one storage file). Throws std::runtime_error
  /// naming the file and what is wrong when it cannot be read at all.
  Ros2Bag(const std::filesystem::path& path, uint64_t max_record_bytes = 512ull << 20);
  ~Ros2Bag();
  Ros2Bag(const Ros2Bag&) = delete;
  Ros2Bag& operator=(const Ros2Bag&) = delete;

  /// Every topic with its type, and its message count where metadata.yaml, the MCAP summary or
  /// the sqlite3 tables say it (Ros2Bag::count() counts the rest by reading).
  const std::vector<BagTopic>& topics() const;
  /// The next message in the bag's order (its files in metadata.yaml's order, each in time
  /// order); nullopt at the end. Damage is stepped over and said in damage(): an MCAP chunk
  /// that fails its CRC or does not decompress is skipped, a file whose records run past its
  /// end or whose sqlite3 pages are corrupt ends there (every message before it kept), and the
  /// next file of a split bag is read.
  std::optional<BagMessage> next();
  /// What was stepped over so far, each naming the file and the byte or row.
  const std::vector<InputDamage>& damage() const;
  /// Reads the whole bag and fills in every topic's count.
  void count();
  double progress() const;
  std::string describe() const;
  /// Storage files, compression, version: for `--list`.
  std::string summary() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A ROS 2 bag's sensor messages as events, in timestamp order (a one-second reorder window):
/// sensor_msgs/msg/PointCloud2 or livox_ros_driver2/msg/CustomMsg (LiDAR), sensor_msgs/msg/Imu,
/// sensor_msgs/msg/NavSatFix (GPS), nav_msgs/msg/Odometry (wheel odometry), decoded as
/// ros2_messages.hpp says.
class Ros2BagSource : public EventSource {
 public:
  /// Throws std::runtime_error if the bag cannot be opened or a named topic is absent or of
  /// another type (the bag's topics listed).
  Ros2BagSource(const std::filesystem::path& bag, const RosbagTopics& topics,
                const Eigen::Isometry3d& T_body_lidar = Eigen::Isometry3d::Identity(),
                uint64_t max_record_bytes = 512ull << 20);
  ~Ros2BagSource() override;
  std::optional<SensorEvent> next() override;
  double progress() const override;
  int64_t totalScans() const override { return total_scans_; }
  std::string describe() const override;
  std::vector<InputDamage> damage() const override;
  int64_t droppedPoints() const { return dropped_points_; }
  int64_t scansWithoutTime() const { return scans_without_time_; }

 private:
  bool readOne();
  std::unique_ptr<Ros2Bag> bag_;
  RosbagTopics topics_;
  Eigen::Isometry3d T_body_lidar_;
  std::vector<int> role_;  ///< per bag topic: -1 unused, 0 lidar, 1 imu, 2 gps, 3 odom
  bool livox_ = false;     ///< the LiDAR topic is a Livox CustomMsg
  ReorderWindow window_;
  int64_t total_scans_ = -1, dropped_points_ = 0, scans_without_time_ = 0;
  std::optional<DamagedInput> pending_damage_;
  bool done_ = false;
};

/// The topics of a bag of either ROS version, with types and counts, and a line about its
/// storage: `gcslam import rosbag BAG --list`.
struct BagListing {
  BagKind kind = BagKind::None;
  std::string storage;
  std::vector<BagTopic> topics;
};
BagListing listBag(const std::filesystem::path& path, uint64_t max_record_bytes = 512ull << 20);

/// The bag's source for `gcslam import rosbag` and `gcslam run --input`: ROS 1 or ROS 2 by
/// content. When the LiDAR or the IMU topic is left empty, every empty topic is chosen as the
/// bag's only one of its type (the LiDAR and the IMU must then exist; GPS and odometry are used
/// if there is exactly one); otherwise the error lists the candidates. With both named, GPS and
/// odometry are read only if named.
std::unique_ptr<EventSource> openBag(const std::filesystem::path& path, RosbagTopics topics,
                                     const Eigen::Isometry3d& T_body_lidar, uint64_t max_record_bytes);

}  // namespace gcslam::io
