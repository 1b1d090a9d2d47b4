#include "fixture_messages.hpp"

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

namespace gcslam::fixture {
namespace {

template <class M>
Message enc(const char* type, const M& m) {
  Message out{type, std::vector<uint8_t>(static_cast<size_t>(m.getEncodedSize()))};
  m.encode(out.bytes.data(), 0, static_cast<int>(out.bytes.size()));
  return out;
}

template <size_t N>
void fill(double (&a)[N], double start) {
  for (size_t i = 0; i < N; ++i) a[i] = start + static_cast<double>(i);
}

}  // namespace

std::vector<Message> messages() {
  std::vector<Message> v;
  {
    gcslam::lidar_scan_t m{};
    m.utime = 1000001;
    m.frame_id = "velodyne";
    m.sweep_duration = 0.1f;
    m.num_rings = 16;
    fill(m.body_position_lidar, 0.5);
    m.body_q_wxyz_lidar[0] = 1;
    m.num_points = 3;
    m.x = {1, 2, 3};
    m.y = {4, 5, 6};
    m.z = {7, 8, 9};
    m.intensity = {10, 20, 30};
    m.ring = {0, 7, 15};
    m.t_offset = {0.0f, 0.05f, 0.099f};
    v.push_back(enc("lidar_scan_t", m));
  }
  {
    gcslam::imu_t m{};
    m.utime = 1000002;
    m.frame_id = "body";
    fill(m.angular_velocity, 0.1);
    fill(m.specific_force, 9.0);
    m.has_orientation = true;
    m.q_wxyz_world_body[0] = 1;
    v.push_back(enc("imu_t", m));
  }
  {
    gcslam::wheel_odom_t m{};
    m.utime = 1000003;
    m.frame_id = "body";
    fill(m.linear_velocity, 1.0);
    fill(m.angular_velocity, 0.01);
    fill(m.velocity_variance, 0.001);
    v.push_back(enc("wheel_odom_t", m));
  }
  {
    gcslam::gps_fix_t m{};
    m.utime = 1000004;
    m.frame_id = "gps";
    m.fix_type = gcslam::gps_fix_t::FIX_FIXED;
    m.num_satellites = 12;
    m.latitude_deg = 49.011;
    m.longitude_deg = 8.422;
    m.altitude_m = 112.5;
    fill(m.cov_enu, 0.0004);
    m.has_heading = true;
    m.heading_enu_rad = 1.25;
    m.heading_sigma_rad = 0.003;
    v.push_back(enc("gps_fix_t", m));
  }
  {
    gcslam::odometry_t m{};
    m.utime = 1000005;
    m.frame_id = "odom";
    m.child_frame_id = "body";
    fill(m.position, 10);
    m.q_wxyz[0] = 1;
    fill(m.linear_velocity, 2);
    fill(m.angular_velocity, 0.2);
    fill(m.covariance, 0);
    m.health = gcslam::odometry_t::HEALTH_DEGRADED;
    v.push_back(enc("odometry_t", m));
  }
  {
    gcslam::keyframe_t m{};
    m.id = 42;
    m.utime = 1000006;
    fill(m.position, -1);
    m.q_wxyz[0] = 1;
    fill(m.rel_covariance, 100);
    m.num_points = 2;
    m.x = {0.5f, 1.5f};
    m.y = {2.5f, 3.5f};
    m.z = {4.5f, 5.5f};
    m.intensity = {6, 7};
    v.push_back(enc("keyframe_t", m));
  }
  {
    gcslam::gravity_t m{};
    m.utime = 1000007;
    m.keyframe_id = 42;
    m.up_body[2] = 1;
    m.sigma_rad = 0.002;
    m.weight = 250000;
    m.num_samples = 200;
    m.window_duration = 1.0;
    m.gravity_norm_error = 0.01;
    m.specific_force_spread = 0.2;
    m.mean_angular_rate = 0.05;
    m.velocity_change_rate = 0.3;
    m.is_static = false;
    v.push_back(enc("gravity_t", m));
  }
  {
    gcslam::loop_t m{};
    m.utime = 1000008;
    m.from_id = 3;
    m.to_id = 42;
    fill(m.position, 0.1);
    m.q_wxyz[0] = 1;
    fill(m.covariance, 1);
    m.descriptor_distance = 0.21;
    m.icp_fitness = 0.04;
    v.push_back(enc("loop_t", m));
  }
  {
    gcslam::path_t m{};
    m.utime = 1000009;
    m.frame_id = "map";
    m.num_poses = 2;
    m.ids = {0, 1};
    m.utimes = {100, 200};
    m.position = {{0, 0, 0}, {1, 2, 3}};
    m.q_wxyz = {{1, 0, 0, 0}, {0, 1, 0, 0}};
    v.push_back(enc("path_t", m));
  }
  {
    gcslam::pose_t m{};
    m.utime = 1000010;
    m.frame_id = "map";
    m.child_frame_id = "body";
    fill(m.position, 7);
    m.q_wxyz[0] = 1;
    fill(m.covariance, 0.5);
    v.push_back(enc("pose_t", m));
  }
  {
    gcslam::octomap_t m{};
    m.utime = 1000011;
    m.frame_id = "map";
    m.resolution = 0.2;
    fill(m.min_xyz, -10);
    fill(m.max_xyz, 10);
    m.num_bytes = 4;
    m.data = {1, 2, 3, 4};
    v.push_back(enc("octomap_t", m));
  }
  {
    gcslam::status_t m{};
    m.utime = 1000012;
    m.module = "odometry";
    m.messages_in = 100;
    m.messages_out = 99;
    m.drops = 1;
    m.errors = 0;
    m.latency_mean_ms = 8.5;
    m.latency_p50_ms = 8;
    m.latency_p99_ms = 20;
    m.latency_max_ms = 31;
    m.health = gcslam::status_t::HEALTH_WARN;
    m.message = "one scan dropped";
    v.push_back(enc("status_t", m));
  }
  return v;
}

std::vector<Message> messagesAddedIn(int release) {
  if (release == 1) return messages();
  std::vector<Message> v;
  if (release == 2) {
    gcslam::status2_t m{};
    m.utime = 1000013;
    m.module = "graph";
    m.messages_in = 500;
    m.messages_out = 480;
    m.drops = 2;
    m.errors = 0;
    m.latency_mean_ms = 1.5;
    m.latency_p50_ms = 1;
    m.latency_p99_ms = 4;
    m.latency_max_ms = 30;
    m.health = gcslam::status2_t::HEALTH_OK;
    m.message = "";
    m.num_values = 2;
    m.names = {"tilt_offset_x_rad", "gps_rejected"};
    m.values = {0.002, 3};
    v.push_back(enc("status2_t", m));
  }
  if (release == 3) {
    gcslam::map_match_t m{};
    m.utime = 1000014;
    m.keyframe_id = 12;
    m.map_keyframe_id = 340;
    fill(m.map_position, 25.5);
    m.map_q_wxyz[0] = 1;
    fill(m.position, 0.3);
    m.q_wxyz[0] = 1;
    fill(m.covariance, 0.01);
    m.fitness = 0.02;
    m.relocalising = true;
    fill(m.session_position, -4);
    m.session_q_wxyz[0] = 1;
    v.push_back(enc("map_match_t", m));
  }
  return v;
}

}  // namespace gcslam::fixture
