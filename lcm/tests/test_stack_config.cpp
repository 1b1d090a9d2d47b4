// gcslam::lcm::loadStackConfig: the one way every process of the stack reads its config.
#include <gtest/gtest.h>

#include <filesystem>

#include "gcslam/common/fs.hpp"
#include "gcslam/lcm/stack_config.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

namespace {
fs::path writeConfig(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("gcslam_stack_" + name + ".yaml");
  writeFileAtomic(p, text);
  return p;
}

std::string errorOf(const fs::path& file, const std::vector<std::string>& overrides = {}) {
  try {
    gcslam::lcm::loadStackConfig(file, overrides);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(StackConfig, DefaultsWithoutAFile) {
  const gcslam::lcm::StackConfig sc = gcslam::lcm::loadStackConfig({});
  EXPECT_EQ(sc.channels.lidar, "GCSLAM_LIDAR");
  EXPECT_EQ(sc.channels.status, "GCSLAM_STATUS");
  EXPECT_TRUE(sc.modules.empty());
  EXPECT_EQ(sc.nodeOptions().status_channel, "GCSLAM_STATUS");
  EXPECT_DOUBLE_EQ(sc.nodeOptions().status_period_s, 1.0);
}

TEST(StackConfig, OverridesApplyInOrderAndReachEverySection) {
  const fs::path f = writeConfig("ok", "modules: [odometry]\nchannels:\n  lidar: MY_LIDAR\n"
                                       "runtime:\n  status_period_s: 2.0\n");
  const gcslam::lcm::StackConfig sc =
      gcslam::lcm::loadStackConfig(f, {"channels.imu=MY_IMU", "runtime.status_period_s=3", "runtime.status_period_s=4"});
  EXPECT_EQ(sc.channels.lidar, "MY_LIDAR");
  EXPECT_EQ(sc.channels.imu, "MY_IMU");
  EXPECT_DOUBLE_EQ(sc.runtime.status_period_s, 4.0);
  EXPECT_EQ(sc.modules, std::vector<std::string>{"odometry"});
  EXPECT_EQ(sc.nodeOptions().status_period_s, 4.0);
}

TEST(StackConfig, ErrorsNameTheFileAndTheKey) {
  const std::string dots = errorOf(writeConfig("dots", "channels:\n  lidar: A.B\n"));
  EXPECT_NE(dots.find("channel 'lidar' = 'A.B'"), std::string::npos) << dots;
  const std::string typo = errorOf(writeConfig("typo", "channels:\n  lidr: X\n"));
  EXPECT_NE(typo.find("unknown key 'channels.lidr'"), std::string::npos) << typo;
  const std::string section = errorOf(writeConfig("section", "odometri: {}\n"));
  EXPECT_NE(section.find("unknown section 'odometri'"), std::string::npos) << section;
  EXPECT_NE(section.find("gcslam_stack_section.yaml"), std::string::npos) << section;
  const std::string module = errorOf(writeConfig("module", "modules: [odometry, warp]\n"));
  EXPECT_NE(module.find("module 'warp' is not part of this build"), std::string::npos) << module;
  const std::string level = errorOf(writeConfig("level", "runtime:\n  log_level: loud\n"));
  EXPECT_NE(level.find("runtime.log_level"), std::string::npos) << level;
  const std::string gap = errorOf({}, {"runtime.max_input_gap_s=0"});
  EXPECT_NE(gap.find("max_input_gap_s': 0 is outside its range"), std::string::npos) << gap;
  EXPECT_NE(errorOf(writeConfig("missing", "") / "nope"), "");
}

TEST(StackConfig, EveryModuleOfTheBuildIsASection) {
  const auto sections = gcslam::lcm::stackSections();
  for (const auto& m : gcslam::lcm::stackModules()) EXPECT_EQ(sections.count(m), 1u) << m;
  for (const char* s : {"modules", "channels", "runtime", "simulator"}) EXPECT_EQ(sections.count(s), 1u) << s;
  EXPECT_EQ(gcslam::lcm::splitList("a,,b,c,"), (std::vector<std::string>{"a", "b", "c"}));
}
