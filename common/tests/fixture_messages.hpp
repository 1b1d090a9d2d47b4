#pragma once
// One message of every GC-SLAM LCM type with fixed contents. The committed log
// tests/data/lcmtypes_v1.lcmlog holds exactly these (written by gcslam-write-fixture-log);
// decoding it guards against silent changes of a released type.
#include <cstdint>
#include <string>
#include <vector>

namespace gcslam::fixture {

struct Message {
  std::string type;  ///< also the channel name in the log, e.g. "lidar_scan_t"
  std::vector<uint8_t> bytes;
};

std::vector<Message> messages();

}  // namespace gcslam::fixture
