// A bag written here with the rosbag API, as a Velodyne or Ouster driver would record it.
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/NavSatFix.h>
#include <sensor_msgs/PointCloud2.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>

#include "gcslam/io/ros2bag.hpp"
#include "gcslam/io/rosbag.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

namespace {

void addField(sensor_msgs::PointCloud2& pc, const char* name, uint32_t offset, uint8_t type) {
  sensor_msgs::PointField f;
  f.name = name;
  f.offset = offset;
  f.datatype = type;
  f.count = 1;
  pc.fields.push_back(f);
}

// Velodyne layout: x y z intensity (float32), ring (uint16), time (float32 s after the stamp).
sensor_msgs::PointCloud2 velodyneCloud(double stamp, int n) {
  sensor_msgs::PointCloud2 pc;
  pc.header.stamp = ros::Time(stamp);
  pc.header.frame_id = "velodyne";
  pc.height = 1;
  pc.width = n;
  addField(pc, "x", 0, sensor_msgs::PointField::FLOAT32);
  addField(pc, "y", 4, sensor_msgs::PointField::FLOAT32);
  addField(pc, "z", 8, sensor_msgs::PointField::FLOAT32);
  addField(pc, "intensity", 12, sensor_msgs::PointField::FLOAT32);
  addField(pc, "ring", 16, sensor_msgs::PointField::UINT16);
  addField(pc, "time", 18, sensor_msgs::PointField::FLOAT32);
  pc.point_step = 22;
  pc.row_step = pc.point_step * n;
  pc.is_bigendian = false;
  pc.is_dense = false;
  pc.data.resize(pc.row_step);
  for (int i = 0; i < n; ++i) {
    // Velodyne drivers stamp at the last packet: times are negative, down to -0.1 s.
    const float xyz[4] = {5.0f + i * 0.01f, 1.0f, -0.5f, static_cast<float>(i % 100)};
    const uint16_t ring = static_cast<uint16_t>(i % 16);
    const float t = -0.1f + 0.1f * i / n;
    uint8_t* p = pc.data.data() + i * pc.point_step;
    std::memcpy(p, xyz, 16);
    std::memcpy(p + 16, &ring, 2);
    std::memcpy(p + 18, &t, 4);
  }
  // One NaN point (as organised clouds carry): dropped on import.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(pc.data.data(), &nan, 4);
  return pc;
}

}  // namespace

TEST(Rosbag, ImportsCloudsImuGpsOdomInTimeOrder) {
  const fs::path bag_path = fs::temp_directory_path() / "gcslam_test.bag";
  {
    rosbag::Bag bag(bag_path.string(), rosbag::bagmode::Write);
    const double t0 = 1600000000.0;
    for (int k = 0; k < 5; ++k) {
      const double ts = t0 + 0.1 * (k + 1);
      bag.write("/velodyne_points", ros::Time(ts + 0.01), velodyneCloud(ts, 1000));
    }
    for (int k = 0; k < 60; ++k) {
      sensor_msgs::Imu imu;
      imu.header.stamp = ros::Time(t0 + 0.01 * k);
      imu.angular_velocity.z = 0.1;
      imu.linear_acceleration.z = 9.81;
      imu.orientation_covariance[0] = -1;  // no orientation
      bag.write("/imu", imu.header.stamp, imu);
    }
    sensor_msgs::NavSatFix fix;
    fix.header.stamp = ros::Time(t0 + 0.25);
    fix.latitude = 49.0;
    fix.longitude = 8.4;
    fix.altitude = 100;
    fix.status.status = sensor_msgs::NavSatStatus::STATUS_GBAS_FIX;
    fix.position_covariance = {0.0004, 0, 0, 0, 0.0004, 0, 0, 0, 0.0016};
    bag.write("/fix", fix.header.stamp, fix);
    nav_msgs::Odometry od;
    od.header.stamp = ros::Time(t0 + 0.3);
    od.child_frame_id = "base_link";
    od.twist.twist.linear.x = 1.5;
    od.twist.covariance[0] = 0.01;
    bag.write("/odom", od.header.stamp, od);
    bag.close();
  }
  io::RosbagSource src(bag_path, {"/velodyne_points", "/imu", "/fix", "/odom"});
  EXPECT_EQ(src.totalScans(), 5);
  int scans = 0, imu = 0, gps = 0, odom = 0;
  int64_t last = INT64_MIN;
  while (auto e = src.next()) {
    EXPECT_GE(eventUtime(*e), last) << "timestamp order";
    last = eventUtime(*e);
    if (auto* s = std::get_if<LidarScan>(&*e)) {
      ++scans;
      EXPECT_EQ(s->points.size(), 999u);
      EXPECT_EQ(s->num_rings, 16);
      EXPECT_NEAR(s->sweep_duration, 0.1, 1e-3);
      // The sweep starts at its earliest finite point: point 1 (point 0 is NaN), 0.0999 s
      // before the stamp.
      EXPECT_NEAR(s->utime % 100000, 100, 2) << s->utime;
      EXPECT_NEAR(s->points.back().t, 0.0998, 2e-5);
      EXPECT_EQ(s->points[4].ring, 5);
    } else if (auto* i = std::get_if<ImuSample>(&*e)) {
      ++imu;
      EXPECT_FALSE(i->q_world_body.has_value());
      EXPECT_DOUBLE_EQ(i->specific_force.z(), 9.81);
    } else if (auto* g = std::get_if<GpsFix>(&*e)) {
      ++gps;
      EXPECT_EQ(g->fix_type, FixType::Fixed);
      EXPECT_DOUBLE_EQ(g->cov_enu(2, 2), 0.0016);
    } else if (auto* w = std::get_if<WheelOdom>(&*e)) {
      ++odom;
      EXPECT_DOUBLE_EQ(w->linear_velocity.x(), 1.5);
      EXPECT_DOUBLE_EQ(w->velocity_variance[0], 0.01);
    }
  }
  EXPECT_EQ(scans, 5);
  EXPECT_EQ(imu, 60);
  EXPECT_EQ(gps, 1);
  EXPECT_EQ(odom, 1);
  EXPECT_EQ(src.droppedPoints(), 5);
  // --list (the ROS 2 reader's listing does the same for ROS 1): every topic, its type, its count.
  const auto l = io::listBag(bag_path);
  EXPECT_EQ(l.kind, io::BagKind::Ros1);
  std::map<std::string, std::pair<std::string, int64_t>> topics;
  for (const auto& t : l.topics) topics[t.name] = {t.type, t.messages};
  EXPECT_EQ(topics["/velodyne_points"], std::make_pair(std::string("sensor_msgs/PointCloud2"), int64_t{5}));
  EXPECT_EQ(topics["/imu"], std::make_pair(std::string("sensor_msgs/Imu"), int64_t{60}));
  EXPECT_EQ(topics["/odom"].second, 1);
}

TEST(Rosbag, WrongTopicIsNamedWithTheBagsTopics) {
  const fs::path bag_path = fs::temp_directory_path() / "gcslam_test2.bag";
  {
    rosbag::Bag bag(bag_path.string(), rosbag::bagmode::Write);
    sensor_msgs::Imu imu;
    imu.header.stamp = ros::Time(1.0);
    bag.write("/imu", imu.header.stamp, imu);
  }
  try {
    io::RosbagSource src(bag_path, {"/points", "/imu", "", ""});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no topic /points"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/imu (sensor_msgs/Imu)"), std::string::npos) << e.what();
  }
  try {
    io::RosbagSource src(bag_path, {"/imu", "/imu", "", ""});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("expected sensor_msgs/PointCloud2"), std::string::npos);
  }
}

TEST(Rosbag, AForgedDataLengthIsRefusedNotAllocated) {
  // Defect: a PointCloud2 whose data length said 0x7fffffff took 2.2 GB before failing. The
  // bag's clouds are found by their data length (row_step) followed by their first bytes.
  const fs::path bag_path = fs::temp_directory_path() / "gcslam_forged.bag";
  {
    rosbag::Bag bag(bag_path.string(), rosbag::bagmode::Write);
    for (int k = 0; k < 4; ++k) {
      sensor_msgs::Imu imu;
      imu.header.stamp = ros::Time(1.7e9 + 0.1 * k);
      imu.orientation.w = 1;
      imu.linear_acceleration.z = 9.81;
      bag.write("/imu", imu.header.stamp, imu);
      const auto pc = velodyneCloud(1.7e9 + 0.1 * k + 0.05, 200);
      bag.write("/points", pc.header.stamp, pc);
    }
  }
  std::string bytes;
  {
    std::ifstream in(bag_path, std::ios::binary);
    bytes.assign((std::istreambuf_iterator<char>(in)), {});
  }
  const auto sample = velodyneCloud(0, 200);
  std::string needle(4, '\0');
  const uint32_t len = sample.row_step;
  std::memcpy(needle.data(), &len, 4);
  needle.append(reinterpret_cast<const char*>(sample.data.data()), 8);
  const size_t third = [&] {
    size_t at = 0;
    for (int k = 0; k < 3; ++k) at = bytes.find(needle, at + 1);
    return at;
  }();
  ASSERT_NE(third, std::string::npos);
  const uint32_t forged = 0x7fffffff;
  std::memcpy(bytes.data() + third, &forged, 4);
  std::ofstream(bag_path, std::ios::binary | std::ios::trunc) << bytes;

  io::RosbagSource src(bag_path, {"/points", "/imu", "", ""}, Eigen::Isometry3d::Identity(), 64ull << 20);
  int scans = 0, imu = 0;
  std::optional<io::DamagedInput> damage;
  try {
    while (auto e = src.next()) (std::holds_alternative<LidarScan>(*e) ? scans : imu)++;
  } catch (const io::DamagedInput& d) {
    damage = d;
  }
  ASSERT_TRUE(damage) << "the forged length must be reported";
  EXPECT_EQ(scans, 2);  // the two clouds before it
  EXPECT_GE(imu, 2);
  EXPECT_NE(damage->damage.problem.find("max_record_mb"), std::string::npos) << damage->damage.problem;
  EXPECT_NE(damage->damage.location.find("/points"), std::string::npos) << damage->damage.location;
  fs::remove(bag_path);
}

TEST(Rosbag, ABagWhoseRecordLengthsRunPastItsEndIsNamedBeforeRosbagReadsIt) {
  // Found by fuzz_rosbag: a record header length of ~2.3 GB made rosbag realloc that much
  // before failing (its buffers use realloc, beyond the allocation ceiling).
  const fs::path bag_path = fs::temp_directory_path() / "gcslam_badlen.bag";
  {
    rosbag::Bag bag(bag_path.string(), rosbag::bagmode::Write);
    sensor_msgs::Imu imu;
    imu.header.stamp = ros::Time(1.7e9);
    bag.write("/imu", imu.header.stamp, imu);
  }
  std::string bytes;
  {
    std::ifstream in(bag_path, std::ios::binary);
    bytes.assign((std::istreambuf_iterator<char>(in)), {});
  }
  const uint32_t huge = 0x8a000000u;
  std::memcpy(bytes.data() + 13, &huge, 4);  // the first record's header length
  std::ofstream(bag_path, std::ios::binary | std::ios::trunc) << bytes;
  try {
    io::RosbagSource src(bag_path, {"/imu", "/imu", "", ""});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("damaged at byte 13"), std::string::npos) << e.what();
  }
  std::ofstream(bag_path, std::ios::binary | std::ios::trunc) << "not a bag at all";
  EXPECT_THROW(io::RosbagSource(bag_path, {"/imu", "/imu", "", ""}), std::runtime_error);
  fs::remove(bag_path);
}
