#pragma once
// One message of every GC-SLAM LCM type with fixed contents, in one committed log per release
// of types: tests/data/lcmtypes_v<N>.lcmlog holds the types added in release N (written by
// `gcslam-write-fixture-log OUT N`); decoding them guards against silent changes of a
// released type.
#include <cstdint>
#include <string>
#include <vector>

namespace gcslam::fixture {

struct Message {
  std::string type;  ///< also the channel name in the log, e.g. "lidar_scan_t"
  std::vector<uint8_t> bytes;
};

/// The types of the first release (tests/data/lcmtypes_v1.lcmlog).
std::vector<Message> messages();
/// The types added in release `release` (1: the first ones; 2: status2_t; 3: map_match_t), one log each:
/// tests/data/lcmtypes_v<release>.lcmlog.
std::vector<Message> messagesAddedIn(int release);
constexpr int kLatestRelease = 3;

}  // namespace gcslam::fixture
