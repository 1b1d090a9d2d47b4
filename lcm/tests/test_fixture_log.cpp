// Decodes the committed fixture log. If this fails after a change to lcmtypes/, a released type
// was changed: that makes every recorded log unreadable (LCM's hash check). Add a new type name
// instead, and keep the old one.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include <map>

#include "fixture_messages.hpp"
#include "gcslam/lcm/wire.hpp"
#include "gcslam/gps_fix_t.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/status2_t.hpp"
#include "gcslam/status_t.hpp"

namespace {
std::map<std::string, std::vector<uint8_t>> readLog(int release = 1) {
  std::map<std::string, std::vector<uint8_t>> out;
  const std::string path = std::string(GCSLAM_FIXTURE_DIR) + "/lcmtypes_v" + std::to_string(release) + ".lcmlog";
  ::lcm::LogFile log(path, "r");
  EXPECT_TRUE(log.good()) << "cannot open " << path;
  if (!log.good()) return out;
  while (const ::lcm::LogEvent* e = log.readNextEvent()) {
    const auto* d = static_cast<const uint8_t*>(e->data);
    out[e->channel].assign(d, d + e->datalen);
  }
  return out;
}
}  // namespace

TEST(FixtureLog, EveryTypeOfEveryReleaseDecodesToTheSameBytes) {
  for (int release = 1; release <= gcslam::fixture::kLatestRelease; ++release) {
    const auto logged = readLog(release);
    const auto current = gcslam::fixture::messagesAddedIn(release);
    ASSERT_EQ(logged.size(), current.size()) << "release " << release << ": one message per type expected";
    for (const auto& m : current) {
      auto it = logged.find(m.type);
      ASSERT_NE(it, logged.end()) << m.type << " missing from the fixture log of release " << release;
      EXPECT_EQ(it->second, m.bytes) << m.type << " encodes differently from the released type";
    }
  }
}

TEST(FixtureLog, FieldValuesSurvive) {
  const auto logged = readLog();
  ASSERT_TRUE(logged.count("lidar_scan_t") && logged.count("gps_fix_t") &&
              logged.count("path_t") && logged.count("status_t"));
  gcslam::lidar_scan_t scan;
  const auto& b = logged.at("lidar_scan_t");
  ASSERT_TRUE(gcslam::lcm::wire::check<gcslam::lidar_scan_t>(b.data(), b.size()).ok);
  ASSERT_GT(scan.decode(b.data(), 0, static_cast<int>(b.size())), 0);
  EXPECT_EQ(scan.frame_id, "velodyne");
  ASSERT_EQ(scan.num_points, 3);
  EXPECT_EQ(scan.ring[2], 15);
  EXPECT_FLOAT_EQ(scan.t_offset[1], 0.05f);
  gcslam::gps_fix_t gps;
  const auto& g = logged.at("gps_fix_t");
  ASSERT_GT(gps.decode(g.data(), 0, static_cast<int>(g.size())), 0);
  EXPECT_EQ(gps.fix_type, gcslam::gps_fix_t::FIX_FIXED);
  EXPECT_DOUBLE_EQ(gps.latitude_deg, 49.011);
  gcslam::path_t path;
  const auto& p = logged.at("path_t");
  ASSERT_GT(path.decode(p.data(), 0, static_cast<int>(p.size())), 0);
  ASSERT_EQ(path.num_poses, 2);
  EXPECT_DOUBLE_EQ(path.position[1][2], 3);
  gcslam::status_t st;
  const auto& s = logged.at("status_t");
  ASSERT_GT(st.decode(s.data(), 0, static_cast<int>(s.size())), 0);
  EXPECT_EQ(st.message, "one scan dropped");
  const auto logged2 = readLog(2);
  ASSERT_TRUE(logged2.count("status2_t"));
  const auto& s2 = logged2.at("status2_t");
  ASSERT_TRUE(gcslam::lcm::wire::check<gcslam::status2_t>(s2.data(), s2.size()).ok);
  gcslam::status2_t st2;
  ASSERT_GT(st2.decode(s2.data(), 0, static_cast<int>(s2.size())), 0);
  ASSERT_EQ(st2.num_values, 2);
  EXPECT_EQ(st2.names[0], "tilt_offset_x_rad");
  EXPECT_DOUBLE_EQ(st2.values[1], 3);
}
