// ROS 2 bag reading speed and memory (issue 29), against the ROS 1 reader on the same scans.
//   bench_ros2bag write DIR [SCENARIO (urban)] [SECONDS (10)]
//     writes the scenario's events as DIR/sqlite3, DIR/mcap (uncompressed chunks), DIR/mcap_zstd
//     (ROS 2 bag folders) and DIR/ros1.bag, as a driver records them (PointCloud2 in the
//     Velodyne layout, Imu, NavSatFix, Odometry)
//   bench_ros2bag read BAG
//     reads every event of BAG as `gcslam run --input BAG` does (either ROS version) and prints
//     the time, MB/s of the bag's size, scans/s and this process's peak RSS
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/NavSatFix.h>
#include <sensor_msgs/PointCloud2.h>
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "gcslam/io/ros2bag.hpp"
#include "gcslam/simulator/simulator.hpp"
#include "ros2_bag_writer.hpp"

using namespace gcslam;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

ros::Time rosTime(int64_t utime) { return ros::Time(static_cast<uint32_t>(utime / 1'000'000), static_cast<uint32_t>(utime % 1'000'000) * 1000); }

// The same layout as the ROS 2 writer's: x y z intensity (float32), ring (uint16), time (float32).
sensor_msgs::PointCloud2 ros1Cloud(const LidarScan& s) {
  sensor_msgs::PointCloud2 pc;
  pc.header.stamp = rosTime(s.utime);
  pc.header.frame_id = s.frame_id;
  pc.height = 1;
  pc.width = static_cast<uint32_t>(s.points.size());
  const std::pair<const char*, std::pair<uint32_t, uint8_t>> fields[] = {
      {"x", {0, 7}}, {"y", {4, 7}}, {"z", {8, 7}}, {"intensity", {12, 7}}, {"ring", {16, 4}}, {"time", {18, 7}}};
  for (const auto& [name, f] : fields) {
    sensor_msgs::PointField pf;
    pf.name = name, pf.offset = f.first, pf.datatype = f.second, pf.count = 1;
    pc.fields.push_back(pf);
  }
  pc.point_step = 22;
  pc.row_step = pc.point_step * pc.width;
  pc.data.resize(pc.row_step);
  for (size_t i = 0; i < s.points.size(); ++i) {
    const LidarPoint& p = s.points[i];
    uint8_t* at = pc.data.data() + i * 22;
    const uint16_t ring = static_cast<uint16_t>(p.ring);
    std::memcpy(at, &p.x, 4), std::memcpy(at + 4, &p.y, 4), std::memcpy(at + 8, &p.z, 4);
    std::memcpy(at + 12, &p.intensity, 4), std::memcpy(at + 16, &ring, 2), std::memcpy(at + 18, &p.t, 4);
  }
  return pc;
}

void writeRos1(const fs::path& path, const std::vector<SensorEvent>& events) {
  rosbag::Bag bag(path.string(), rosbag::bagmode::Write);
  for (const auto& e : events) {
    if (const auto* s = std::get_if<LidarScan>(&e)) bag.write("/points", rosTime(s->utime), ros1Cloud(*s));
    if (const auto* i = std::get_if<ImuSample>(&e)) {
      sensor_msgs::Imu m;
      m.header.stamp = rosTime(i->utime);
      m.angular_velocity.x = i->angular_velocity.x(), m.angular_velocity.y = i->angular_velocity.y();
      m.angular_velocity.z = i->angular_velocity.z();
      m.linear_acceleration.x = i->specific_force.x(), m.linear_acceleration.y = i->specific_force.y();
      m.linear_acceleration.z = i->specific_force.z();
      m.orientation_covariance[0] = -1;
      bag.write("/imu", m.header.stamp, m);
    }
  }
  bag.close();
}

uint64_t folderBytes(const fs::path& p) {
  if (!fs::is_directory(p)) return fs::file_size(p);
  uint64_t n = 0;
  for (const auto& e : fs::directory_iterator(p)) n += e.is_regular_file() ? e.file_size() : 0;
  return n;
}

int write(const fs::path& dir, const std::string& scenario, double seconds) {
  auto sp = sim::ScenarioParams::preset(scenario);
  sp.duration_s = seconds;
  sim::Simulator s(sp);
  std::vector<SensorEvent> events;
  while (auto e = s.next())
    if (std::holds_alternative<LidarScan>(*e) || std::holds_alternative<ImuSample>(*e)) events.push_back(std::move(*e));
  fs::create_directories(dir);
  using S = testdata::Ros2BagOptions::Storage;
  testdata::Ros2BagOptions sqlite, mcap, zstd;
  sqlite.storage = S::Sqlite;
  mcap.chunk_compression = "";
  zstd.chunk_compression = "zstd";
  testdata::writeRos2Bag(dir / "sqlite3", events, sqlite);
  testdata::writeRos2Bag(dir / "mcap", events, mcap);
  testdata::writeRos2Bag(dir / "mcap_zstd", events, zstd);
  writeRos1(dir / "ros1.bag", events);
  for (const char* b : {"sqlite3", "mcap", "mcap_zstd", "ros1.bag"})
    std::printf("wrote %s: %.1f MB\n", (dir / b).c_str(), folderBytes(dir / b) / 1e6);
  return 0;
}

int read(const fs::path& bag) {
  const auto t0 = Clock::now();
  const auto src = io::openBag(bag, {"/points", "/imu", "", ""}, Eigen::Isometry3d::Identity(), 512ull << 20);
  int64_t scans = 0, points = 0, other = 0;
  while (auto e = src->next()) {
    if (const auto* s = std::get_if<LidarScan>(&*e)) ++scans, points += static_cast<int64_t>(s->points.size());
    else ++other;
  }
  const double t = std::chrono::duration<double>(Clock::now() - t0).count();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const double mb = folderBytes(bag) / 1e6;
  std::printf("%-40s %7.1f MB  %6.2f s  %7.1f MB/s  %6.1f scans/s  (%lld scans, %.0f k points each, %lld other)  peak RSS %.0f MiB\n",
              bag.c_str(), mb, t, mb / t, scans / t, static_cast<long long>(scans), scans ? points / 1e3 / scans : 0.0,
              static_cast<long long>(other), ru.ru_maxrss / 1024.0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 3 && std::string(argv[1]) == "write")
    return write(argv[2], argc > 3 ? argv[3] : "urban", argc > 4 ? std::atof(argv[4]) : 10.0);
  if (argc == 3 && std::string(argv[1]) == "read") return read(argv[2]);
  std::fprintf(stderr, "usage: bench_ros2bag write DIR [SCENARIO] [SECONDS] | bench_ros2bag read BAG\n");
  return 2;
}
