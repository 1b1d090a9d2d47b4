#pragma once
// A small ROS 2 bag writer for tests and benchmarks (not a product: GC-SLAM reads bags, it
// does not record them): sensor events as the ROS 2 messages a driver publishes (CDR), into
// an sqlite3 or MCAP bag folder with its metadata.yaml, split, chunked and compressed as asked.
#include <filesystem>
#include <string>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam::testdata {

struct Ros2BagOptions {
  enum class Storage { Sqlite, Mcap } storage = Storage::Mcap;
  std::string chunk_compression = "zstd";  ///< MCAP: "", "zstd", "lz4"
  bool chunked = true;                     ///< MCAP: messages in chunks, or at the top level
  bool summary = true;                     ///< MCAP: the summary section and message indexes
  size_t chunk_bytes = 1 << 20;            ///< MCAP: a chunk closed beyond this
  int files = 1;                           ///< split over this many files (by message count)
  std::string compression_mode;            ///< bag-level zstd: "", "file", "message"
  bool big_endian = false;                 ///< CDR of every message
  bool livox = false;                      ///< the LiDAR as livox_ros_driver2/msg/CustomMsg
};

/// Writes `events` to the bag folder `dir` (created; topics /points, /imu, /fix, /odom).
void writeRos2Bag(const std::filesystem::path& dir, const std::vector<SensorEvent>& events, const Ros2BagOptions& o);

/// One message's CDR, as writeRos2Bag writes it.
std::string encodeRos2(const SensorEvent& e, bool big_endian = false, bool livox = false);

}  // namespace gcslam::testdata
