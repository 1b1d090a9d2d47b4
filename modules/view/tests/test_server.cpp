// The server: pages get frames that decode to what the stack sent; it is read-only, serves only
// this machine by default, and a page that takes nothing does not hold the others.
#include <gtest/gtest.h>
#include <ifaddrs.h>

#include <atomic>

#include "gcslam/view/server.hpp"
#include "ws_client.hpp"

using namespace gcslam;
using namespace gcslam::view;
using viewtest::WsPage;

namespace {

ServerParams anyPort() {
  ServerParams p;
  p.port = 0;
  return p;
}

bool has(const std::vector<Frame>& frames, FrameType t) {
  for (const auto& f : frames)
    if (!f.text && frameType(f.bytes) == t) return true;
  return false;
}

/// A non-loopback IPv4 address of this machine, or "".
std::string externalAddress() {
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return "";
  std::string out;
  for (ifaddrs* i = list; i && out.empty(); i = i->ifa_next)
    if (i->ifa_addr && i->ifa_addr->sa_family == AF_INET) {
      char buf[INET_ADDRSTRLEN];
      inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(i->ifa_addr)->sin_addr, buf, sizeof(buf));
      if (std::string(buf).rfind("127.", 0) != 0) out = buf;
    }
  freeifaddrs(list);
  return out;
}

bool canConnect(const std::string& address, int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, address.c_str(), &a.sin_addr);
  const bool ok = ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0;
  ::close(fd);
  return ok;
}

}  // namespace

TEST(ViewServer, PageFramesDecodeToThePointsPosesAndStatusesSent) {
  Scene scene;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(4, 5, 6);
  ChunkData c{3, 77, T, {}};
  for (int i = 0; i < 5000; ++i) c.points.push_back({float(i), 1, 2, 3});
  scene.addChunk(c);
  scene.setKeyframes({{3, 77, T}});
  scene.addTrajectoryPoint(TrajectoryKind::Odometry, 77, Eigen::Vector3d(4, 5, 6));
  ModuleStatus st;
  st.module = "graph";
  st.messages_in = 12;
  st.values = {{"tilt_offset_x_rad", 0.0012}};
  scene.setStatus(st);
  Server server(scene, anyPort());
  WsPage page(server.port());
  ASSERT_TRUE(page.waitFor([](const auto& f) { return has(f, FrameType::Chunk) && has(f, FrameType::Keyframes); }, 10));
  bool chunk = false, keyframes = false, trajectory = false, status = false;
  for (const auto& f : page.frames()) {
    if (f.text) {
      const auto j = nlohmann::json::parse(f.bytes);
      if (j["type"] == "status") {
        EXPECT_EQ(j["modules"][0]["module"], "graph");
        EXPECT_EQ(j["modules"][0]["messages_in"], 12);
        EXPECT_DOUBLE_EQ(j["modules"][0]["values"]["tilt_offset_x_rad"].get<double>(), 0.0012);
        status = true;
      }
      continue;
    }
    switch (frameType(f.bytes)) {
      case FrameType::Chunk: {
        const auto d = decodeChunk(f.bytes);
        EXPECT_EQ(d.id, 3);
        ASSERT_EQ(d.points.size(), 5000u);
        EXPECT_EQ(d.points[4999].x, 4999.f);
        EXPECT_LT((d.T_map_chunk.translation() - T.translation()).norm(), 1e-12);
        chunk = true;
        break;
      }
      case FrameType::Keyframes:
        EXPECT_EQ(decodeKeyframes(f.bytes).at(0).utime, 77);
        keyframes = true;
        break;
      case FrameType::Trajectory:
        EXPECT_EQ(decodeTrajectory(f.bytes).points.at(0).p, Eigen::Vector3d(4, 5, 6));
        trajectory = true;
        break;
      default:
        break;
    }
  }
  EXPECT_TRUE(chunk && keyframes && trajectory && status);
  // Live: what arrives later reaches the open page.
  scene.setScan(ScanData{123, T, {{1, 2, 3, 4}}});
  ASSERT_TRUE(page.waitFor([](const auto& f) { return has(f, FrameType::Scan); }, 10));
}

TEST(ViewServer, ServesThePageAndIsReadOnly) {
  Scene scene;
  scene.addLoop(LoopEdge{1, 9, 5});
  Server server(scene, anyPort());
  const auto index = viewtest::http(server.port(), "GET", "/");
  EXPECT_EQ(index.status, 200);
  EXPECT_NE(index.body.find("three/three.min.js"), std::string::npos);
  EXPECT_GT(viewtest::http(server.port(), "GET", "/three/three.min.js").body.size(), 100'000u);
  EXPECT_NE(viewtest::http(server.port(), "GET", "/view.js").body.find("WebSocket"), std::string::npos);
  EXPECT_EQ(viewtest::http(server.port(), "GET", "/etc/passwd").status, 404);
  EXPECT_EQ(viewtest::http(server.port(), "GET", "/../CMakeLists.txt").status, 404);
  EXPECT_EQ(viewtest::http(server.port(), "POST", "/").status, 405);
  EXPECT_EQ(viewtest::http(server.port(), "PUT", "/ws").status, 405);
  const auto snap = unpackSnapshot(viewtest::http(server.port(), "GET", "/snapshot").body);
  EXPECT_TRUE(has(snap, FrameType::Loops));
  // What a page sends is ignored (counted), and the page stays connected.
  WsPage page(server.port());
  ASSERT_TRUE(page.waitFor([](const auto& f) { return has(f, FrameType::Loops); }, 10));
  page.sendText("{\"publish\": \"GCSLAM_POSE\"}");
  for (int i = 0; i < 100 && server.stats().page_messages_ignored == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(server.stats().page_messages_ignored, 1u);
  scene.addLoop(LoopEdge{2, 10, 6});
  EXPECT_TRUE(page.waitFor([](const auto& f) { return f.size() >= 2 && has({f.back()}, FrameType::Loops); }, 10));
}

TEST(ViewServer, OtherHostsAreRefusedUnlessOpened) {
  const std::string external = externalAddress();
  if (external.empty()) GTEST_SKIP() << "this machine has no non-loopback IPv4 address to connect from";
  Scene scene;
  Server local(scene, anyPort());
  EXPECT_TRUE(canConnect("127.0.0.1", local.port()));
  EXPECT_FALSE(canConnect(external, local.port())) << "the default server answered on " << external;
  ServerParams open = anyPort();
  open.bind = "0.0.0.0";
  Server opened(scene, open);
  EXPECT_TRUE(canConnect(external, opened.port())) << "--bind 0.0.0.0 did not open the server on " << external;
}

TEST(ViewServer, AStalledPageNeitherHoldsTheOthersNorTheScene) {
  Scene scene;
  ServerParams p = anyPort();
  p.write_timeout_s = 2;
  Server server(scene, p);
  viewtest::StalledPage stalled(server.port());
  ASSERT_NE(stalled.answer().find("101"), std::string::npos) << stalled.answer();
  WsPage page(server.port());
  // 10 Hz of scans (thinned to 30 k points, 0.5 MB each) for 3 s: far more than the stalled page's buffers.
  std::vector<PointXYZI> pts(60'000, PointXYZI{1, 2, 3, 4});
  const int scans = 30;
  for (int i = 1; i <= scans; ++i) {
    scene.setScan(ScanData{i, Eigen::Isometry3d::Identity(), pts});
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(scene.stats().scans, uint64_t(scans));  // the scene took every scan without waiting
  ASSERT_TRUE(page.waitFor([&](const auto& f) {
    for (const auto& fr : f)
      if (!fr.text && frameType(fr.bytes) == FrameType::Scan && decodeScan(fr.bytes).utime == scans) return true;
    return false;
  }, 10)) << "the good page did not get the newest scan";
  for (int i = 0; i < 100 && server.stats().pages_dropped == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const auto s = server.stats();
  EXPECT_GE(s.scans_skipped, 1u) << "the stalled page was queued instead of skipped";
  EXPECT_GE(s.pages_dropped, 1u) << "the stalled page was never dropped";
  server.stop();  // returns although a page never read
}

// From LCM to the page: the stack's messages, through the node, the assembler, the scene and
// the WebSocket, decode on the page's side to what was published.
#include "gcslam/keyframe_t.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/odometry_t.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/status2_t.hpp"
#include "gcslam/view/node.hpp"

TEST(ViewServer, StackMessagesReachThePageAsSent) {
  ::lcm::LCM lcm("memq://");
  Scene scene;
  Assembler assembler(scene);
  const gcslam::lcm::Channels ch;
  ViewNode node(lcm, ch, assembler);
  Server server(scene, anyPort());
  WsPage page(server.port());

  gcslam::keyframe_t kf{};
  kf.id = 0;
  kf.utime = 1'000'000;
  kf.q_wxyz[0] = 1;
  kf.num_points = 3;
  kf.x = {1, 2, 3};
  kf.y = {4, 5, 6};
  kf.z = {7, 8, 9};
  kf.intensity = {10, 11, 12};
  lcm.publish(ch.keyframe, &kf);
  gcslam::path_t path{};
  path.utime = 1'000'000;
  path.frame_id = "map";
  path.num_poses = 1;
  path.ids = {0};
  path.utimes = {1'000'000};
  path.position = {{0.5, -0.5, 0.25}};
  path.q_wxyz = {{1, 0, 0, 0}};
  lcm.publish(ch.path, &path);
  gcslam::odometry_t odo{};
  odo.utime = 1'050'000;
  odo.frame_id = "odom";
  odo.child_frame_id = "body";
  odo.position[0] = 2;
  odo.q_wxyz[0] = 1;
  gcslam::lidar_scan_t scan{};
  scan.utime = 1'000'000;
  scan.frame_id = "velodyne";
  scan.sweep_duration = 0.1f;
  scan.body_q_wxyz_lidar[0] = 1;
  scan.num_points = 2;
  scan.x = {1, 1};
  scan.y = {2, 2};
  scan.z = {3, 3};
  scan.intensity = {4, 4};
  scan.ring = {0, 1};
  scan.t_offset = {0, 0.05f};
  lcm.publish(ch.lidar, &scan);
  lcm.publish(ch.odometry, &odo);
  gcslam::status2_t st{};
  st.module = "graph";
  st.messages_in = 41;
  st.num_values = 1;
  st.names = {"tilt_offset_y_rad"};
  st.values = {-0.002};
  lcm.publish(ch.status, &st);
  while (lcm.handleTimeout(0) > 0) {
  }
  EXPECT_EQ(node.messagesIn(), 5);
  EXPECT_EQ(node.drops(), 0);

  auto all = [](const std::vector<Frame>& f) {
    bool status = false;
    for (const auto& fr : f)
      if (fr.text && fr.bytes.find("tilt_offset_y_rad") != std::string::npos) status = true;
    return has(f, FrameType::Chunk) && has(f, FrameType::Keyframes) && has(f, FrameType::Scan) &&
           has(f, FrameType::Trajectory) && status;
  };
  ASSERT_TRUE(page.waitFor(all, 10));
  for (const auto& f : page.frames()) {
    if (f.text) continue;
    switch (frameType(f.bytes)) {
      case FrameType::Chunk: {
        const auto c = decodeChunk(f.bytes);
        ASSERT_EQ(c.points.size(), 3u);
        EXPECT_EQ(c.points[2].x, 3);
        EXPECT_EQ(c.points[2].y, 6);
        EXPECT_EQ(c.points[2].z, 9);
        EXPECT_EQ(c.points[2].intensity, 12);
        break;
      }
      case FrameType::Keyframes:
        EXPECT_EQ(decodeKeyframes(f.bytes).at(0).T_map_body.translation(), Eigen::Vector3d(0.5, -0.5, 0.25));
        break;
      case FrameType::Scan: {
        const auto s = decodeScan(f.bytes);
        EXPECT_EQ(s.points.size(), 2u);
        // at the odometry of its sweep (x = 2), moved by the path's correction (+0.5, -0.5, +0.25)
        EXPECT_LT((s.T_map_lidar.translation() - Eigen::Vector3d(2.5, -0.5, 0.25)).norm(), 1e-9);
        break;
      }
      case FrameType::Trajectory:
        EXPECT_EQ(decodeTrajectory(f.bytes).points.at(0).p.x(), 2);
        break;
      default:
        break;
    }
  }
  // A damaged message is dropped and counted, never shown.
  const uint8_t junk[12] = {1, 2, 3};
  lcm.publish(ch.keyframe, junk, sizeof(junk));
  while (lcm.handleTimeout(0) > 0) {
  }
  EXPECT_EQ(node.drops(), 1);
}
