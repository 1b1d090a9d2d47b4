#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "gcslam/common/fs.hpp"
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

TEST(Trajectory, TumKeepsCoordinatesOfAnyMagnitude) {
  // Defect: a 256-byte line buffer cut "%f" of 1e300 short, leaving a line with no newline.
  auto v = sample();
  for (auto& p : v) p.T.translation() *= 1e300;
  writeTum(tmp("huge.tum"), v);
  const auto r = readTum(tmp("huge.tum"));
  ASSERT_EQ(r.size(), v.size());
  for (size_t i = 1; i < v.size(); ++i)
    EXPECT_NEAR(r[i].T.translation().x() / v[i].T.translation().x(), 1.0, 1e-12);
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
  const std::string before = readFile(target);
  // The temporary file is the target's name + ".tmp." + this process's id + "." + a counter
  // (unique per writer, so that two threads writing one file never share it).
  auto tempOf = [](const fs::path& p) {
    const std::string prefix = p.filename().string() + ".tmp." + std::to_string(::getpid()) + ".";
    for (const auto& e : fs::directory_iterator(p.parent_path()))
      if (e.path().filename().string().rfind(prefix, 0) == 0) return e.path();
    return fs::path(p.string() + ".tmp.none");
  };
  auto noTempLeft = [&] { return !fs::exists(tempOf(target)); };
  // While a new version is being written the old one stays whole; a writer that stops before
  // commit() (an exception mid-write) leaves the old one and no temporary file.
  {
    AtomicFile f(target);
    f.stream() << "half a line";
    f.stream().flush();
    EXPECT_EQ(readFile(target), before);
    EXPECT_TRUE(fs::exists(tempOf(target))) << "the new version goes to the temporary file";
  }
  EXPECT_EQ(readFile(target), before);
  EXPECT_TRUE(noTempLeft());
  // A rename that fails (the target is a non-empty directory) throws, naming the target, and
  // leaves nothing behind.
  const auto dir_target = tmp("atomic_dir.tum");
  fs::remove_all(dir_target);
  fs::create_directories(dir_target / "inside");
  try {
    writeTum(dir_target, sample());
    FAIL() << "renaming over a directory must fail";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("atomic_dir.tum"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(dir_target / "inside"));
  EXPECT_FALSE(fs::exists(tempOf(dir_target)));
  // A missing folder is named before anything is written.
  try {
    writeTum(tmp("missing_dir") / "x.tum", sample());
    FAIL() << "writing into a missing folder must fail";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing_dir"), std::string::npos) << e.what();
  }
  // A successful write replaces the old version whole.
  auto shorter = sample();
  shorter.resize(3);
  writeTum(target, shorter);
  EXPECT_EQ(readTum(target).size(), 3u);
  EXPECT_TRUE(noTempLeft());
}

TEST(Trajectory, NumbersBeyondTheTimeRangeAreRefusedNotOverflowed) {
  // Found by fuzz_trajectory: a KITTI frame index of 1e80 overflowed frame * 100000 (undefined
  // behaviour); a TUM time of 1e300 s cannot be microseconds either.
  const auto dir = std::filesystem::temp_directory_path() / ("gcslam_traj_range_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  auto errorOf = [&](const std::string& text, bool kitti) {
    const auto p = dir / "t.txt";
    std::ofstream(p) << text;
    try {
      kitti ? gcslam::readKitti(p) : gcslam::readTum(p);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(errorOf("1e80 1 0 0 0 0 1 0 0 0 0 1 0\n", true).find("frame index above"), std::string::npos);
  EXPECT_NE(errorOf("1e300 0 0 0 0 0 0 1\n", false).find("out of range"), std::string::npos);
  EXPECT_NE(errorOf("1 nan 0 0 0 0 0 1\n", false), "");
  EXPECT_EQ(errorOf("1700000000.5 0 0 0 0 0 0 1\n", false), "");
  std::filesystem::remove_all(dir);
}
