// The scene: the point budget holds, a page gets only what it lacks, a slow page gets the newest
// scan instead of a backlog; the assembler places keyframes, scans and GPS fixes.
#include <gtest/gtest.h>

#include <random>

#include "gcslam/view/assembler.hpp"

using namespace gcslam;
using namespace gcslam::view;

namespace {

std::vector<PointXYZI> cloud(size_t n, float offset = 0) {
  std::vector<PointXYZI> p(n);
  for (size_t i = 0; i < n; ++i) p[i] = PointXYZI{offset + float(i) * 0.01f, float(i % 100), 0, 1};
  return p;
}

size_t framesOf(const std::vector<Frame>& frames, FrameType t) {
  size_t n = 0;
  for (const auto& f : frames)
    if (!f.text && frameType(f.bytes) == t) ++n;
  return n;
}

Eigen::Isometry3d at(double x, double y, double yaw = 0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, 0);
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

}  // namespace

TEST(ViewScene, PointBudgetHoldsAndEveryChunkStaysInTheMap) {
  Scene scene(SceneParams{10'000});
  for (int id = 0; id < 100; ++id) scene.addChunk(ChunkData{id, id, Eigen::Isometry3d::Identity(), cloud(1000)});
  const auto s = scene.stats();
  EXPECT_EQ(s.chunks, 100u);
  EXPECT_EQ(s.map_points_received, 100'000u);
  EXPECT_LE(s.map_points, 10'000u);
  EXPECT_GE(s.map_points, 5'000u);  // thinned by halves: never below half the budget
  EXPECT_EQ(s.stride, 16u);
  size_t sent = 0;
  for (const auto& f : scene.snapshot())
    if (!f.text && frameType(f.bytes) == FrameType::Chunk) sent += decodeChunk(f.bytes).points.size();
  EXPECT_EQ(sent, s.map_points);
}

TEST(ViewScene, APageGetsOnlyWhatItLacks) {
  Scene scene;
  ClientSync page;
  scene.addChunk(ChunkData{0, 0, Eigen::Isometry3d::Identity(), cloud(100)});
  scene.addChunk(ChunkData{1, 0, Eigen::Isometry3d::Identity(), cloud(100)});
  for (int i = 0; i < 5; ++i) scene.addTrajectoryPoint(TrajectoryKind::Odometry, i, Eigen::Vector3d(i, 0, 0));
  auto first = scene.collect(page, SIZE_MAX);
  EXPECT_EQ(framesOf(first, FrameType::Chunk), 2u);
  EXPECT_TRUE(scene.collect(page, SIZE_MAX).empty());  // nothing new
  scene.addTrajectoryPoint(TrajectoryKind::Odometry, 5, Eigen::Vector3d(5, 0, 0));
  scene.addChunk(ChunkData{1, 0, Eigen::Isometry3d::Identity(), cloud(50)});  // replaced
  const auto next = scene.collect(page, SIZE_MAX);
  ASSERT_EQ(framesOf(next, FrameType::Chunk), 1u);
  ASSERT_EQ(framesOf(next, FrameType::Trajectory), 1u);
  for (const auto& f : next)
    if (!f.text && frameType(f.bytes) == FrameType::Trajectory) {
      const auto t = decodeTrajectory(f.bytes);
      EXPECT_EQ(t.first, 5u);  // appended, not resent
      ASSERT_EQ(t.points.size(), 1u);
      EXPECT_EQ(t.points[0].utime, 5);
    }
}

TEST(ViewScene, ARoundStopsAtItsByteBudgetAndTheRestFollows) {
  Scene scene;
  for (int id = 0; id < 10; ++id) scene.addChunk(ChunkData{id, 0, Eigen::Isometry3d::Identity(), cloud(10'000)});
  ClientSync page;
  size_t chunks = 0, rounds = 0;
  for (auto f = scene.collect(page, 300'000); !f.empty(); f = scene.collect(page, 300'000), ++rounds)
    chunks += framesOf(f, FrameType::Chunk);
  EXPECT_EQ(chunks, 10u);
  EXPECT_GE(rounds, 5u);
}

TEST(ViewScene, ASlowPageGetsTheNewestScanAndTheSkipIsCounted) {
  Scene scene;
  ClientSync page;
  scene.setScan(ScanData{1, Eigen::Isometry3d::Identity(), cloud(10)});
  ASSERT_EQ(framesOf(scene.collect(page, SIZE_MAX), FrameType::Scan), 1u);
  for (int i = 2; i <= 11; ++i) scene.setScan(ScanData{i, Eigen::Isometry3d::Identity(), cloud(10)});
  const auto f = scene.collect(page, SIZE_MAX);
  ASSERT_EQ(framesOf(f, FrameType::Scan), 1u);
  EXPECT_EQ(decodeScan(f.back().bytes).utime, 11);
  EXPECT_EQ(page.scans_skipped, 9u);
}

TEST(ViewScene, ScanIsThinnedToItsBudget) {
  Scene scene(SceneParams{1000, 1000});
  scene.setScan(ScanData{1, Eigen::Isometry3d::Identity(), cloud(28'800)});
  ClientSync page;
  const auto f = scene.collect(page, SIZE_MAX);
  EXPECT_LE(decodeScan(f.back().bytes).points.size(), 1000u);
  EXPECT_GE(decodeScan(f.back().bytes).points.size(), 500u);
}

TEST(ViewScene, ThinnedTrajectoryIsResentFromTheStart) {
  Scene scene(SceneParams{1000, 1000, 100});
  ClientSync page;
  for (int i = 0; i < 100; ++i) scene.addTrajectoryPoint(TrajectoryKind::Pose, i, Eigen::Vector3d(i, 0, 0));
  scene.collect(page, SIZE_MAX);
  scene.addTrajectoryPoint(TrajectoryKind::Pose, 100, Eigen::Vector3d(100, 0, 0));  // over the cap: halved
  for (const auto& f : scene.collect(page, SIZE_MAX))
    if (!f.text && frameType(f.bytes) == FrameType::Trajectory) {
      const auto t = decodeTrajectory(f.bytes);
      EXPECT_EQ(t.first, 0u);
      EXPECT_LE(t.points.size(), 52u);
      EXPECT_EQ(t.points.back().utime, 100);  // the newest is kept
    }
}

TEST(ViewAssembler, KeyframeWaitsAtOdometryMovedByTheNewestCorrection) {
  Scene scene;
  Assembler a(scene);
  a.keyframe(0, 0, at(0, 0), cloud(10));
  a.keyframe(1, 1, at(10, 0), cloud(10));
  // The graph moves keyframe 1 by +2 m in y; keyframe 2 (not placed yet) moves with it.
  a.path({{0, 0, at(0, 0)}, {1, 1, at(10, 2)}});
  a.keyframe(2, 2, at(20, 0), cloud(10));
  int found = 0;
  for (const auto& f : scene.snapshot())
    if (!f.text && frameType(f.bytes) == FrameType::Chunk) {
      const auto c = decodeChunk(f.bytes);
      if (c.id != 2) continue;
      ++found;
      EXPECT_LT((c.T_map_chunk.translation() - Eigen::Vector3d(20, 2, 0)).norm(), 1e-9);
    }
  EXPECT_EQ(found, 1);
}

TEST(ViewAssembler, ScanIsPlacedAtTheOdometryOfItsSweep) {
  Scene scene;
  Assembler a(scene);
  ScanIn s;
  s.utime = 1'000'000;
  s.T_body_lidar.translation() = Eigen::Vector3d(0, 0, 1.5);
  s.points.resize(5);
  a.scan(std::move(s));
  EXPECT_EQ(scene.stats().scans, 0u);  // waits for its odometry
  a.odometry(StampedPose{1'050'000, at(7, 3)});
  ASSERT_EQ(scene.stats().scans, 1u);
  const auto f = scene.snapshot();
  for (const auto& fr : f) {
    if (fr.text || frameType(fr.bytes) != FrameType::Scan) continue;
    EXPECT_LT((decodeScan(fr.bytes).T_map_lidar.translation() - Eigen::Vector3d(7, 3, 1.5)).norm(), 1e-9);
  }
}

TEST(ViewAssembler, GpsAlignmentRecoversYawAndOffset) {
  // A route in the map frame; the same route in ENU rotated by 0.6 rad and shifted, with noise.
  const double yaw = 0.6;
  const Eigen::Vector3d t(120, -40, 3);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 0.05);
  std::vector<Eigen::Vector3d> map, enu;
  std::vector<double> w;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(0.5 * i, 10 * std::sin(0.02 * i), 0.01 * i);
    map.push_back(p);
    enu.push_back(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * p + t + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    w.push_back(1);
  }
  const auto a = fitGpsAlignment(map, enu, w, 5.0);
  ASSERT_TRUE(a);
  EXPECT_NEAR(a->yaw, yaw, 1e-3);
  EXPECT_LT((a->t - t).norm(), 0.1);
  // A route that has not spread yet gives no alignment.
  std::vector<Eigen::Vector3d> short_map(map.begin(), map.begin() + 5), short_enu(enu.begin(), enu.begin() + 5);
  EXPECT_FALSE(fitGpsAlignment(short_map, short_enu, std::vector<double>(5, 1.0), 5.0));
}
