// The server: pages get frames that decode to what the stack sent; it is read-only, serves only
// this machine by default, and a page that takes nothing does not hold the others.
#include <gtest/gtest.h>
#include <ifaddrs.h>

#include <atomic>

#include "gcslam/view/server.hpp"
#include "ws_client.hpp"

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
  // 10 Hz of 60k-point scans (1 MB each) for 3 s: far more than the stalled page's buffers.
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
