// The wire format: every frame decodes to what was encoded; damage is refused, never read past.
#include <gtest/gtest.h>

#include "gcslam/view/protocol.hpp"

using namespace gcslam;
using namespace gcslam::view;

namespace {

Eigen::Isometry3d pose(double x, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, -2 * x, 0.5);
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d(0.1, 0.2, 1).normalized()).toRotationMatrix();
  return T;
}

void expectPose(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  EXPECT_LT((a.translation() - b.translation()).norm(), 1e-12);
  EXPECT_LT((a.linear() - b.linear()).norm(), 1e-12);
}

}  // namespace

TEST(ViewProtocol, ChunkRoundTrip) {
  ChunkData c{42, 1700000000123456, pose(3, 0.4), {}};
  for (int i = 0; i < 1000; ++i) c.points.push_back({float(i), float(-i) * 0.5f, 0.01f * i, float(i % 256)});
  const Frame f = encodeChunk(c);
  EXPECT_FALSE(f.text);
  EXPECT_EQ(f.bytes.size(), 88u + 16u * 1000u);
  EXPECT_EQ(frameType(f.bytes), FrameType::Chunk);
  const ChunkData d = decodeChunk(f.bytes);
  EXPECT_EQ(d.id, 42);
  EXPECT_EQ(d.utime, 1700000000123456);
  EXPECT_EQ(d.layer, 0);
  // A saved map's chunk says so in its header's layer byte, which the page reads.
  c.layer = 1;
  const Frame prior = encodeChunk(c);
  EXPECT_EQ(static_cast<uint8_t>(prior.bytes[5]), 1);
  EXPECT_EQ(decodeChunk(prior.bytes).layer, 1);
  expectPose(d.T_map_chunk, c.T_map_chunk);
  ASSERT_EQ(d.points.size(), 1000u);
  for (size_t i = 0; i < 1000; ++i) {
    EXPECT_EQ(d.points[i].x, c.points[i].x);
    EXPECT_EQ(d.points[i].z, c.points[i].z);
    EXPECT_EQ(d.points[i].intensity, c.points[i].intensity);
  }
}

TEST(ViewProtocol, PosesTrajectoriesLoopsGpsScanRoundTrip) {
  std::vector<KeyframePose> k = {{0, 10, pose(0, 0)}, {1, 20, pose(1, 0.1)}, {5, 30, pose(2, -0.3)}};
  const auto kd = decodeKeyframes(encodeKeyframes(k).bytes);
  ASSERT_EQ(kd.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(kd[i].id, k[i].id);
    EXPECT_EQ(kd[i].utime, k[i].utime);
    expectPose(kd[i].T_map_body, k[i].T_map_body);
  }

  std::vector<TrajectoryPoint> t = {{100, {1, 2, 3}}, {200, {4, 5, 6}}};
  const auto td = decodeTrajectory(encodeTrajectory(TrajectoryKind::Pose, 7, t.data(), t.size()).bytes);
  EXPECT_EQ(td.which, TrajectoryKind::Pose);
  EXPECT_EQ(td.first, 7u);
  ASSERT_EQ(td.points.size(), 2u);
  EXPECT_EQ(td.points[1].utime, 200);
  EXPECT_EQ(td.points[1].p, Eigen::Vector3d(4, 5, 6));

  const auto ld = decodeLoops(encodeLoops({{3, 90, 1234}, {7, 120, 5678}}).bytes);
  ASSERT_EQ(ld.size(), 2u);
  EXPECT_EQ(ld[1].from_id, 7);
  EXPECT_EQ(ld[1].to_id, 120);
  EXPECT_EQ(ld[1].utime, 5678);

  std::vector<GpsPoint> g = {{1, {1, 2, 3}, 0.02f, 4}, {2, {-1, -2, -3}, 1.5f, 1}, {3, {0, 0, 9}, 0.5f, 2}};
  GpsAlignment a{true, 0.7, {10, 20, 30}};
  const auto gd = decodeGps(encodeGps(5, a, g.data(), g.size()).bytes);
  EXPECT_EQ(gd.first, 5u);
  EXPECT_TRUE(gd.alignment.aligned);
  EXPECT_EQ(gd.alignment.yaw, 0.7);
  EXPECT_EQ(gd.alignment.t, a.t);
  ASSERT_EQ(gd.points.size(), 3u);
  EXPECT_EQ(gd.points[2].enu, g[2].enu);
  EXPECT_EQ(gd.points[1].sigma_h, 1.5f);
  EXPECT_EQ(gd.points[0].fix, 4);
  EXPECT_EQ(encodeGps(0, a, g.data(), g.size()).bytes.size() % 8, 0u);

  ScanData s{99, pose(5, 1), {{1, 2, 3, 4}, {5, 6, 7, 8}}};
  const auto sd = decodeScan(encodeScan(s).bytes);
  EXPECT_EQ(sd.utime, 99);
  expectPose(sd.T_map_lidar, s.T_map_lidar);
  ASSERT_EQ(sd.points.size(), 2u);
  EXPECT_EQ(sd.points[1].y, 6);
}

TEST(ViewProtocol, SnapshotKeepsFramesAndTheirAlignment) {
  std::vector<Frame> frames = {Frame{"{\"type\":\"info\"}", true}, encodeLoops({{1, 2, 3}}),
                               encodeChunk(ChunkData{1, 2, pose(1, 1), {{1, 2, 3, 4}}})};
  const std::string packed = packSnapshot(frames);
  size_t pos = 0;
  for (const auto& f : frames) {  // every frame starts at a multiple of 8: the page's typed arrays need it
    EXPECT_EQ((pos + 8) % 8, 0u);
    pos += 8 + f.bytes.size();
    pos += (8 - pos % 8) % 8;
  }
  const auto back = unpackSnapshot(packed);
  ASSERT_EQ(back.size(), 3u);
  EXPECT_TRUE(back[0].text);
  EXPECT_EQ(back[0].bytes, frames[0].bytes);
  EXPECT_EQ(back[2].bytes, frames[2].bytes);
  EXPECT_THROW(unpackSnapshot(packed.substr(0, packed.size() - 9)), std::runtime_error);
}

TEST(ViewProtocol, DamagedFramesAreRefused) {
  const std::string good = encodeChunk(ChunkData{1, 2, pose(0, 0), {{1, 2, 3, 4}, {5, 6, 7, 8}}}).bytes;
  EXPECT_THROW(decodeChunk(good.substr(0, good.size() - 1)), std::runtime_error);  // truncated
  std::string bad_magic = good;
  bad_magic[0] = 'X';
  EXPECT_THROW(decodeChunk(bad_magic), std::runtime_error);
  std::string bad_type = good;
  bad_type[4] = 77;
  EXPECT_THROW(frameType(bad_type), std::runtime_error);
  EXPECT_THROW(decodeKeyframes(good), std::runtime_error);  // a chunk is not keyframes
  EXPECT_THROW(frameType("GCV"), std::runtime_error);
  std::string huge_count = good;
  huge_count[8] = huge_count[9] = huge_count[10] = huge_count[11] = char(0xff);
  EXPECT_THROW(decodeChunk(huge_count), std::runtime_error);
}
