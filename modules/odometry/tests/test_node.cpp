// The odometry's LCM node with a live checkpoint (decision 78): the keyframes it published are
// kept on disk, so that a power cut, which kills a downstream module together with the
// odometry, loses none of them: the restarted odometry publishes again those the resumed
// module says it missed.
#include <gtest/gtest.h>

#include <filesystem>

#include "gcslam/common/checkpoint.hpp"
#include "gcslam/odometry/node.hpp"
#include "gcslam/simulator/simulator.hpp"
#include "process.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

namespace {

/// As a live process's loop does: every message LCM holds, then the scans the node holds for
/// its late limit (lcm::Node::setLateLimit).
void drain(::lcm::LCM& lcm, gcslam::lcm::Node* node = nullptr) {
  while (lcm.handleTimeout(0) > 0 || (node && node->idle())) {
  }
}

size_t filesIn(const fs::path& dir) {
  size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

}  // namespace

TEST(OdometryNode, AfterAPowerCutTheRestartedOdometryPublishesAgainTheKeyframesAResumedModuleMissed) {
  const fs::path dir = testdata::freshDir("odometry_node_recent");
  ::lcm::LCM bus("memq://");
  ASSERT_TRUE(bus.good());
  gcslam::lcm::NodeOptions o;
  o.status_period_s = 0;
  o.checkpoint.dir = dir / "checkpoint";
  o.checkpoint.session = checkpoint::newSessionId();
  o.checkpoint.config_hash = 1;
  const gcslam::lcm::Channels ch;

  // What a downstream module hears on GCSLAM_KEYFRAME.
  gcslam::lcm::Node listener(bus, "listener", gcslam::lcm::NodeOptions{"GCSLAM_STATUS", 0});
  std::vector<Keyframe> heard;
  listener.subscribe<gcslam::keyframe_t>(ch.keyframe, [&](Keyframe k) { heard.push_back(std::move(k)); });

  {
    odometry::OdometryNode node(bus, odometry::Params{}, ch, o);
    ASSERT_FALSE(node.resume().resumed);
    auto sp = sim::ScenarioParams::preset("demo");
    sp.duration_s = 14;
    sim::Simulator s(sp);
    while (auto e = s.next()) {
      if (const auto* scan = std::get_if<LidarScan>(&*e)) listener.publish(ch.lidar, gcslam::lcm::toLcm(*scan));
      if (const auto* imu = std::get_if<ImuSample>(&*e)) listener.publish(ch.imu, gcslam::lcm::toLcm(*imu));
      drain(bus, &node);
    }
  }  // the process ends here: what its writer had queued is on disk, as after a SIGKILL that came later
  const std::vector<Keyframe> published = std::move(heard);
  heard.clear();
  ASSERT_GE(published.size(), 8u) << "the demo's first 14 s make about a keyframe a second";
  EXPECT_EQ(filesIn(o.checkpoint.dir / "odometry_keyframes"), published.size());

  // Restarted with the mapping, whose checkpoint ends three keyframes earlier than the
  // odometry's: it says so on GCSLAM_STATUS, and gets exactly those three again.
  odometry::OdometryNode node(bus, odometry::Params{}, ch, o);
  ASSERT_TRUE(node.resume().resumed);
  const size_t missed = 3;
  ModuleStatus st;
  st.module = "mapping";
  st.values = {{"resume_utime", static_cast<double>(published[published.size() - missed - 1].utime)},
               {"resume_age_s", 0.0}};
  listener.publish("GCSLAM_STATUS", gcslam::lcm::toLcm(st));
  drain(bus);
  ASSERT_EQ(heard.size(), missed);
  for (size_t i = 0; i < missed; ++i) {
    const Keyframe& a = published[published.size() - missed + i];
    EXPECT_EQ(heard[i].id, a.id);
    EXPECT_EQ(heard[i].utime, a.utime);
    EXPECT_EQ(heard[i].cloud.size(), a.cloud.size());
    EXPECT_TRUE(heard[i].T_odom_body.isApprox(a.T_odom_body, 1e-12));
  }
  // One resume is served once.
  listener.publish("GCSLAM_STATUS", gcslam::lcm::toLcm(st));
  drain(bus);
  EXPECT_EQ(heard.size(), missed);
}
