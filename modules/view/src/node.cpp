#include "gcslam/view/node.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <thread>

#include "gcslam/common/lcm_log.hpp"

namespace gcslam::view {

ViewNode::ViewNode(::lcm::LCM& lcm, const lcm::Channels& ch, Assembler& assembler, size_t scan_points)
    : Node(lcm, "view", lcm::NodeOptions{ch.status, 0}) {
  subscribe<gcslam::keyframe_t>(ch.keyframe, [&assembler](const Keyframe& k) {
    std::vector<PointXYZI> pts(k.cloud.size());
    for (size_t i = 0; i < pts.size(); ++i)
      pts[i] = PointXYZI{k.cloud[i].x(), k.cloud[i].y(), k.cloud[i].z(), i < k.intensity.size() ? k.intensity[i] : 0.0f};
    assembler.keyframe(k.id, k.utime, k.T_odom_body, std::move(pts));
  });
  subscribe<gcslam::path_t>(ch.path, [&assembler](KeyframePath p) { assembler.path(std::move(p.poses)); });
  subscribe<gcslam::odometry_t>(ch.odometry,
                                [&assembler](const OdometryEstimate& e) { assembler.odometry({e.utime, e.T_odom_body}); });
  subscribe<gcslam::pose_t>(ch.pose, [&assembler](const CorrectedPose& p) { assembler.pose({p.utime, p.T_map_body}); });
  // Only the scan's thinned points are copied out of its message (the expensive part at 64 beams).
  subscribe<gcslam::lidar_scan_t>(
      ch.lidar,
      [&assembler](const LidarScan& s) {
        ScanIn in;
        in.utime = s.utime;
        in.sweep_duration = s.sweep_duration;
        in.T_body_lidar = s.T_body_lidar;
        in.points.reserve(s.points.size());
        for (const auto& q : s.points) in.points.push_back(PointXYZI{q.x, q.y, q.z, q.intensity});
        assembler.scan(std::move(in));
      },
      [budget = std::max<size_t>(scan_points, 1)](const gcslam::lidar_scan_t& m) { return lcm::fromLcm(m, budget); });
  subscribe<gcslam::loop_t>(ch.loop,
                            [&assembler](const LoopClosure& l) { assembler.loop(LoopEdge{l.from_id, l.to_id, l.utime}); });
  subscribe<gcslam::gps_fix_t>(ch.gps, [&assembler](const GpsFix& f) { assembler.gps(f); });
  subscribe<gcslam::status2_t>(ch.status, [&assembler](ModuleStatus s) { assembler.status(std::move(s)); });
}

ReplayProgress replayLog(const std::filesystem::path& log, ::lcm::LCM& lcm, double speed, uint64_t max_event_bytes,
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
