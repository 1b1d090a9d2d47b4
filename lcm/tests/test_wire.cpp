#include <gtest/gtest.h>

#include <random>

#include "fixture_messages.hpp"
#include "gcslam/lcm/wire.hpp"
#include "gcslam/gps_fix_t.hpp"
#include "gcslam/gravity_t.hpp"
#include "gcslam/imu_t.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/loop_t.hpp"
#include "gcslam/map_match_t.hpp"
#include "gcslam/octomap_t.hpp"
#include "gcslam/odometry_t.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/pose_t.hpp"
#include "gcslam/status2_t.hpp"
#include "gcslam/status_t.hpp"
#include "gcslam/wheel_odom_t.hpp"

using namespace gcslam;

namespace {

template <class Msg>
gcslam::lcm::wire::Result checkBytes(const std::vector<uint8_t>& b) {
  return gcslam::lcm::wire::check<Msg>(b.data(), static_cast<int64_t>(b.size()));
}

// Checks one type's layout against its real encoding, then its rejection of damage.
template <class Msg>
void exercise(const std::vector<uint8_t>& good) {
  const auto r = checkBytes<Msg>(good);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.size, static_cast<int64_t>(good.size()));
  // Every truncation is rejected and never crashes decode.
  for (size_t len = 0; len < good.size(); ++len) {
    std::vector<uint8_t> t(good.begin(), good.begin() + len);
    EXPECT_FALSE(checkBytes<Msg>(t).ok) << "truncated to " << len;
  }
  std::vector<uint8_t> longer = good;
  longer.push_back(0);
  EXPECT_FALSE(checkBytes<Msg>(longer).ok);
  std::vector<uint8_t> bad_hash = good;
  bad_hash[0] ^= 0xFF;
  EXPECT_FALSE(checkBytes<Msg>(bad_hash).ok);
  // Random corruption after the hash: whenever the check accepts, decode must succeed safely.
  std::mt19937 rng(7);
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<uint8_t> c = good;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) c[8 + rng() % (c.size() - 8)] = static_cast<uint8_t>(rng());
    if (checkBytes<Msg>(c).ok) {
      Msg m;
      EXPECT_GE(m.decode(c.data(), 0, static_cast<int>(c.size())), 0);
    }
  }
}

std::vector<uint8_t> fixtureOf(const std::string& type) {
  for (int release = 1; release <= fixture::kLatestRelease; ++release)
    for (auto& m : fixture::messagesAddedIn(release))
      if (m.type == type) return m.bytes;
  ADD_FAILURE() << "no fixture for " << type;
  return {};
}

}  // namespace

TEST(LcmWire, LayoutsMatchEveryType) {
  exercise<lidar_scan_t>(fixtureOf("lidar_scan_t"));
  exercise<imu_t>(fixtureOf("imu_t"));
  exercise<wheel_odom_t>(fixtureOf("wheel_odom_t"));
  exercise<gps_fix_t>(fixtureOf("gps_fix_t"));
  exercise<odometry_t>(fixtureOf("odometry_t"));
  exercise<keyframe_t>(fixtureOf("keyframe_t"));
  exercise<gravity_t>(fixtureOf("gravity_t"));
  exercise<loop_t>(fixtureOf("loop_t"));
  exercise<path_t>(fixtureOf("path_t"));
  exercise<pose_t>(fixtureOf("pose_t"));
  exercise<octomap_t>(fixtureOf("octomap_t"));
  exercise<status_t>(fixtureOf("status_t"));
  exercise<status2_t>(fixtureOf("status2_t"));
  exercise<map_match_t>(fixtureOf("map_match_t"));
}

TEST(LcmWire, ForgedCountIsRejectedBeforeDecode) {
  std::vector<uint8_t> b = fixtureOf("lidar_scan_t");
  // Offset of num_points: hash 8, utime 8, "velodyne" 4+9, float 4, int16 2, double[3] 24,
  // double[4] 32.
  const size_t at = 8 + 8 + 13 + 4 + 2 + 24 + 32;
  ASSERT_EQ(b[at + 3], 3) << "layout of the fixture changed";
  for (uint32_t forged : {0x7FFFFFFFu, 0x80000000u, 4u, 1000000u}) {
    b[at] = forged >> 24;
    b[at + 1] = (forged >> 16) & 0xFF;
    b[at + 2] = (forged >> 8) & 0xFF;
    b[at + 3] = forged & 0xFF;
    const auto r = checkBytes<lidar_scan_t>(b);
    EXPECT_FALSE(r.ok) << forged;
  }
  // A string length running past the end is caught too.
  std::vector<uint8_t> s = fixtureOf("status_t");
  s[16] = 0x7F;
  EXPECT_FALSE(checkBytes<status_t>(s).ok);
}
