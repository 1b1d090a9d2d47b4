#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/trajectory.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

namespace {
std::vector<StampedPose> sample() {
  std::vector<StampedPose> v;
  for (int i = 0; i < 20; ++i) {
    StampedPose p;
    p.utime = 1317042651000000 + i * 100000 + 7;
    p.T.linear() = rotationYpr(0.1 * i, 0.01 * i, -0.02 * i);
    p.T.translation() << i * 1.5, -0.25 * i, 0.01 * i * i;
    v.push_back(p);
  }
  return v;
}
fs::path tmp(const std::string& name) { return fs::temp_directory_path() / ("gcslam_" + name); }
}  // namespace

TEST(Trajectory, TumRoundTrip) {
  const auto v = sample();
  writeTum(tmp("a.tum"), v);
  const auto r = readTum(tmp("a.tum"));
  ASSERT_EQ(r.size(), v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    EXPECT_EQ(r[i].utime, v[i].utime);
    EXPECT_LT((r[i].T.translation() - v[i].T.translation()).norm(), 2e-6);
    EXPECT_LT(rotationAngle(r[i].T.linear().transpose() * v[i].T.linear()), 1e-8);
  }
  EXPECT_NEAR(pathLength(r), pathLength(v), 1e-4);
}

TEST(Trajectory, KittiRoundTrip) {
  const auto v = sample();
  writeKitti(tmp("a.kitti"), v);
  const auto r = readKitti(tmp("a.kitti"));
  ASSERT_EQ(r.size(), v.size());
  for (size_t i = 0; i < v.size(); ++i)
    EXPECT_LT((r[i].T.translation() - v[i].T.translation()).norm(), 1e-7);
}

TEST(Trajectory, MalformedLinesNameFileAndLine) {
  {
    std::ofstream f(tmp("bad.tum"));
    f << "# comment\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n";
  }
  try {
    readTum(tmp("bad.tum"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.tum:3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(readTum(tmp("does_not_exist.tum")), std::runtime_error);
}

TEST(Trajectory, WriteIsAtomic) {
  const auto target = tmp("atomic.tum");
  writeTum(target, sample());
  const auto before = fs::file_size(target);
  // A failing write (directory missing) must leave nothing behind and not touch other files.
  EXPECT_THROW(writeTum(tmp("missing_dir") / "x.tum", sample()), std::runtime_error);
  EXPECT_EQ(fs::file_size(target), before);
  for (const auto& e : fs::directory_iterator(fs::temp_directory_path()))
    EXPECT_EQ(e.path().filename().string().find("gcslam_atomic.tum.tmp"), std::string::npos);
}
