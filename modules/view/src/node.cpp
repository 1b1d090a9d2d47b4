#include "gcslam/view/node.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <thread>

#include "gcslam/common/lcm_convert.hpp"
#include "gcslam/common/lcm_log.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/gps_fix_t.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/loop_t.hpp"
#include "gcslam/odometry_t.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/pose_t.hpp"
#include "gcslam/status2_t.hpp"

namespace gcslam::view {

ViewNode::ViewNode(lcm::LCM& lcm, const Channels& ch, Assembler& a, size_t scan_points)
    : Node(lcm, "view", NodeOptions{ch.status, 0}) {
  subscribe<gcslam::keyframe_t>(ch.keyframe, [&a](const gcslam::keyframe_t& m) {
    std::vector<PointXYZI> pts(static_cast<size_t>(m.num_points));
    for (size_t i = 0; i < pts.size(); ++i) pts[i] = PointXYZI{m.x[i], m.y[i], m.z[i], m.intensity[i]};
    a.keyframe(m.id, m.utime, fromPositionQwxyz(m.position, m.q_wxyz), std::move(pts));
  });
  subscribe<gcslam::path_t>(ch.path, [&a](const gcslam::path_t& m) {
    std::vector<KeyframePose> k(static_cast<size_t>(m.num_poses));
    for (size_t i = 0; i < k.size(); ++i)
      k[i] = KeyframePose{m.ids[i], m.utimes[i], fromPositionQwxyz(m.position[i].data(), m.q_wxyz[i].data())};
    a.path(std::move(k));
  });
  subscribe<gcslam::odometry_t>(ch.odometry, [&a](const gcslam::odometry_t& m) { a.odometry(fromLcm(m)); });
  subscribe<gcslam::pose_t>(ch.pose, [&a](const gcslam::pose_t& m) { a.pose(fromLcm(m)); });
  subscribe<gcslam::lidar_scan_t>(ch.lidar, [&a, budget = scan_points](const gcslam::lidar_scan_t& m) {
    const size_t n = static_cast<size_t>(std::max(0, m.num_points));
    if (m.x.size() != n || m.y.size() != n || m.z.size() != n || m.intensity.size() != n)
      throw std::invalid_argument("lidar_scan_t: array sizes disagree with num_points");
    ScanIn s;
    s.utime = m.utime;
    s.sweep_duration = m.sweep_duration;
    s.T_body_lidar = fromPositionQwxyz(m.body_position_lidar, m.body_q_wxyz_lidar);
    const size_t stride = std::max<size_t>(1, (n + budget - 1) / std::max<size_t>(budget, 1));
    s.points.reserve(n / stride + 1);
    for (size_t i = 0; i < n; i += stride) s.points.push_back(PointXYZI{m.x[i], m.y[i], m.z[i], m.intensity[i]});
    a.scan(std::move(s));
  });
  subscribe<gcslam::loop_t>(ch.loop, [&a](const gcslam::loop_t& m) { a.loop(LoopEdge{m.from_id, m.to_id, m.utime}); });
  subscribe<gcslam::gps_fix_t>(ch.gps, [&a](const gcslam::gps_fix_t& m) { a.gps(fromLcm(m)); });
  subscribe<gcslam::status2_t>(ch.status, [&a](const gcslam::status2_t& m) {
    ModuleStatus s;
    s.module = m.module;
    s.utime = m.utime;
    s.messages_in = m.messages_in;
    s.messages_out = m.messages_out;
    s.drops = m.drops;
    s.errors = m.errors;
    s.latency_p50_ms = m.latency_p50_ms;
    s.latency_p99_ms = m.latency_p99_ms;
    s.latency_max_ms = m.latency_max_ms;
    s.health = m.health;
    s.message = m.message;
    for (int i = 0; i < m.num_values; ++i) s.values.emplace_back(m.names[i], m.values[i]);
    a.status(std::move(s));
  });
}

ReplayProgress replayLog(const std::filesystem::path& log, lcm::LCM& lcm, double speed, uint64_t max_event_bytes,
                         const std::atomic<bool>& stop, const std::function<void(const ReplayProgress&)>& progress) {
  using Clock = std::chrono::steady_clock;
  LcmLogReader reader(log, max_event_bytes);
  ReplayProgress pr;
  pr.size = reader.size();
  const auto wall0 = Clock::now();
  auto last_report = wall0;
  while (!stop) {
    auto ev = reader.next();
    if (!ev) break;
    if (pr.events == 0) pr.first_utime = ev->timestamp;
    pr.last_utime = ev->timestamp;
    if (speed > 0) {
      const auto due = wall0 + std::chrono::microseconds(int64_t(double(ev->timestamp - pr.first_utime) / speed));
      while (!stop && Clock::now() < due)
        std::this_thread::sleep_until(std::min(due, Clock::now() + std::chrono::milliseconds(100)));
    }
    lcm.publish(ev->channel, ev->data.data(), static_cast<unsigned>(ev->data.size()));
    while (lcm.handleTimeout(0) > 0) {
    }
    ++pr.events;
    pr.bytes = reader.position();
    if (progress && Clock::now() - last_report > std::chrono::seconds(1)) {
      progress(pr);
      last_report = Clock::now();
    }
  }
  return pr;
}

}  // namespace gcslam::view
