// The planner client: GCSLAM_OCTOMAP from the mapping node over LCM (in-process memq://), its
// answers on a known box scene, and the executable fed by lcm-logplayer over udpm:// inside a
// private network namespace.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/mapping/node.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/simulator/sensors.hpp"
#include "gcslam/simulator/world.hpp"
#include "planner_client.hpp"
#include "process.hpp"

using namespace gcslam;
using namespace gcslam::testdata;
namespace fs = std::filesystem;

namespace {

/// Flat ground at z = 0 and a 2 m x 4 m x 3 m block from x = 10 m.
std::unique_ptr<sim::World> boxScene() {
  return sim::makeBoxWorld({{{10, -2, 0}, {12, 2, 3}, sim::Material::Building}}, 0.0);
}

/// A keyframe message of a body standing at (x, y, 1 m), level, facing +x.
gcslam::keyframe_t keyframeAt(const sim::World& w, sim::LidarSim& lidar, int64_t id, double x, double y) {
  std::vector<sim::PoseSample> samples;
  for (int i = 0; i < 8; ++i) samples.push_back({i * 0.05, {x, y, 1.0}, {0, 0, 0}});
  const sim::SplineTrajectory traj(samples, 0.05);
  const LidarScan s = lidar.scan(w, traj, 0.1, 0);
  gcslam::keyframe_t m{};
  m.id = id;
  m.utime = 1000000 + id * 1000000;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, 1.0);
  toPositionQwxyz(T, m.position, m.q_wxyz);
  for (const auto& p : s.points) {
    m.x.push_back(p.x);
    m.y.push_back(p.y);
    m.z.push_back(p.z);
    m.intensity.push_back(p.intensity);
  }
  m.num_points = static_cast<int32_t>(m.x.size());
  return m;
}

struct Received {
  std::vector<std::vector<uint8_t>> maps;
  void handle(const ::lcm::ReceiveBuffer* rb, const std::string&) {
    const auto* b = static_cast<const uint8_t*>(rb->data);
    maps.emplace_back(b, b + rb->data_size);
  }
};

/// The node fed three keyframes of the box scene over memq://; every GCSLAM_OCTOMAP it sent.
std::vector<std::vector<uint8_t>> mapsFromTheNode(const fs::path& dir, std::unique_ptr<gcslam::lcm::Node>* keep = nullptr) {
  ::lcm::LCM lcm("memq://");
  EXPECT_TRUE(lcm.good());
  Received rx;
  lcm.subscribe("GCSLAM_OCTOMAP", &Received::handle, &rx);
  gcslam::lcm::StackConfig sc;
  sc.config = config::Config::fromText("mapping: {publish_period_s: 0.5, plots: false, octomap: {max_range_m: 25, free_range_m: 20}}", "test");
  gcslam::lcm::NodeOptions o;
  o.status_period_s = 0;
  o.execution = gcslam::Execution::Inline;
  o.out_dir = dir;
  auto node = mapping::makeNode(lcm, sc, o);
  const auto w = boxScene();
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 1);
  for (int64_t i = 0; i < 3; ++i) {
    const auto m = keyframeAt(*w, lidar, i, 0, -1.0 + i);
    lcm.publish("GCSLAM_KEYFRAME", &m);
    while (lcm.handleTimeout(0) > 0) {
    }
  }
  node->finish();
  while (lcm.handleTimeout(0) > 0) {
  }
  if (keep) *keep = std::move(node);
  return rx.maps;
}

}  // namespace

TEST(PlannerClient, AnswersFreeOccupiedAndUnknownOnTheMapTheNodePublished) {
  const fs::path dir = freshDir("planner_memq");
  const auto maps = mapsFromTheNode(dir);
  // One per keyframe 1 s apart (period 0.5 s), and the final one.
  ASSERT_EQ(maps.size(), 4u);
  const auto view = planner::MapView::fromLcm(maps.back().data(), static_cast<int64_t>(maps.back().size()));
  EXPECT_NEAR(view.resolution(), 0.2, 1e-12);
  EXPECT_EQ(view.at({5, 0, 1}), planner::Cell::Free);          // between the sensor and the block
  EXPECT_EQ(view.at({10.05, 0, 1}), planner::Cell::Occupied);  // its front face
  EXPECT_EQ(view.at({16, 0, 1}), planner::Cell::Unknown);      // in its shadow
  EXPECT_EQ(view.at({0, 0, 30}), planner::Cell::Unknown);      // never seen
  const auto clear = view.path({1, 0, 1}, {8, 0.5, 1.2});
  EXPECT_TRUE(clear.free);
  const auto wall = view.path({1, 0, 1}, {15, 0, 1});
  EXPECT_FALSE(wall.free);
  EXPECT_EQ(wall.blocked_by, planner::Cell::Occupied);
  EXPECT_NEAR(wall.where.x(), 10.0, 0.15);  // a voxel of the face (at x = 10 m, between two voxels)
  const auto shadow = view.path({12.5, 3, 1}, {20, 0, 1});
  EXPECT_FALSE(shadow.free);
  EXPECT_EQ(shadow.blocked_by, planner::Cell::Unknown);

  // The message carries the node's own map: the same voxels, the same states.
  octomap::OcTree saved((dir / "map.bt").string());
  size_t compared = 0, differ = 0;
  for (auto it = saved.begin_leafs(), end = saved.end_leafs(); it != end; ++it, ++compared) {
    const octomap::OcTreeNode* n = view.tree().search(it.getKey(), it.getDepth());
    if (!n || view.tree().isNodeOccupied(n) != saved.isNodeOccupied(*it)) ++differ;
  }
  EXPECT_GT(compared, 1000u);
  EXPECT_EQ(differ, 0u);
  // A damaged message is refused with a reason, not decoded.
  auto bad = maps.back();
  bad.resize(bad.size() / 2);
  EXPECT_THROW(planner::MapView::fromLcm(bad.data(), static_cast<int64_t>(bad.size())), std::runtime_error);
  fs::remove_all(dir);
}

TEST(PlannerClient, TheExecutableAnswersOverMulticastInAPrivateNetworkNamespace) {
  if (runCmd("unshare --net sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo'").code != 0 ||
      runCmd("command -v lcm-logplayer").code != 0)
    GTEST_SKIP() << "needs unshare --net (root) and lcm-logplayer";
  const fs::path dir = freshDir("planner_udpm");
  const auto maps = mapsFromTheNode(dir);
  ASSERT_FALSE(maps.empty());
  {
    ::lcm::LogFile log((dir / "map.lcmlog").string(), "w");
    ::lcm::LogEvent e{};
    e.eventnum = 0;
    e.timestamp = 1;
    e.channel = "GCSLAM_OCTOMAP";
    e.datalen = static_cast<int32_t>(maps.back().size());
    e.data = const_cast<uint8_t*>(maps.back().data());
    ASSERT_EQ(log.writeEvent(&e), 0);
  }
  const std::string url = "udpm://239.255.76.67:7667?ttl=0";
  const std::string cmd = "unshare --net sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && (" +
                          bin("gcslam-planner-client") + " --lcm-url \"" + url +
                          "\" --once --timeout 20 --query 5,0,1 --query 10.05,0,1 --query 16,0,1 --path 1,0,1:15,0,1 &" +
                          " sleep 1; lcm-logplayer --lcm-url=\"" + url + "\" " + (dir / "map.lcmlog").string() + "; wait)'";
  const CmdResult r = runCmd(cmd);
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("point 5.00,0.00,1.00: free"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("point 10.05,0.00,1.00: occupied"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("point 16.00,0.00,1.00: unknown"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("-> 15.00,0.00,1.00: not free (occupied voxel at "), std::string::npos) << r.output;
  fs::remove_all(dir);
}
