#include <gtest/gtest.h>

#include "gcslam/common/config.hpp"

using gcslam::config::Config;
using gcslam::config::ConfigError;

namespace {
struct Params {
  double voxel = 0.5;
  int iterations = 10;
  bool enabled = true;
  std::string name = "a";
  std::vector<double> lever = {0, 0, 0};
  static Params fromYaml(const gcslam::config::Section& s) {
    Params p;
    s.get("voxel", p.voxel).get("iterations", p.iterations).get("enabled", p.enabled);
    s.get("name", p.name).get("lever", p.lever);
    s.checkNoUnknownKeys();
    return p;
  }
};

std::string errorOf(const std::string& yaml, const std::vector<std::string>& sets = {}) {
  try {
    auto c = Config::fromText(yaml, "test.yaml");
    for (const auto& s : sets) c.applyOverride(s);
    Params::fromYaml(c.section("odometry"));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Config, ReadsTypedValuesAndKeepsDefaults) {
  auto c = Config::fromText("odometry:\n  voxel: 0.25\n  enabled: false\n  lever: [1, 2.5, -3]\n",
                            "t");
  const auto p = Params::fromYaml(c.section("odometry"));
  EXPECT_DOUBLE_EQ(p.voxel, 0.25);
  EXPECT_EQ(p.iterations, 10);
  EXPECT_FALSE(p.enabled);
  EXPECT_EQ(p.name, "a");
  ASSERT_EQ(p.lever.size(), 3u);
  EXPECT_DOUBLE_EQ(p.lever[1], 2.5);
  EXPECT_DOUBLE_EQ(p.lever[2], -3);
}

TEST(Config, AbsentSectionGivesDefaults) {
  auto c = Config::fromText("other: {}\n", "t");
  const auto p = Params::fromYaml(c.section("odometry"));
  EXPECT_DOUBLE_EQ(p.voxel, 0.5);
}

TEST(Config, RejectsUnknownKeyNamingIt) {
  const std::string e = errorOf("odometry:\n  voxle: 0.3\n");
  EXPECT_NE(e.find("unknown key 'odometry.voxle'"), std::string::npos) << e;
  EXPECT_NE(e.find("test.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("voxel"), std::string::npos) << "lists the known keys: " << e;
}

TEST(Config, RejectsMistypedValues) {
  EXPECT_NE(errorOf("odometry:\n  voxel: abc\n").find("expected a number"), std::string::npos);
  EXPECT_NE(errorOf("odometry:\n  iterations: 2.5\n").find("expected an integer"),
            std::string::npos);
  EXPECT_NE(errorOf("odometry:\n  enabled: yes please\n").find("true or false"),
            std::string::npos);
  EXPECT_NE(errorOf("odometry:\n  lever: 3\n").find("expected a list"), std::string::npos);
  EXPECT_NE(errorOf("odometry:\n  voxel: [1, 2]\n").find("expected a value"), std::string::npos);
}

TEST(Config, OverridesApplyAndAreChecked) {
  auto c = Config::fromText("odometry:\n  voxel: 0.25\n", "t");
  c.applyOverride("odometry.voxel=0.75");
  c.applyOverride("odometry.lever=[4, 5, 6]");
  c.applyOverride("odometry.name=hello");
  const auto p = Params::fromYaml(c.section("odometry"));
  EXPECT_DOUBLE_EQ(p.voxel, 0.75);
  EXPECT_DOUBLE_EQ(p.lever[0], 4);
  EXPECT_EQ(p.name, "hello");
  EXPECT_NE(errorOf("odometry: {}\n", {"odometry.bogus=1"}).find("unknown key"),
            std::string::npos);
  EXPECT_NE(errorOf("odometry: {}\n", {"odometry.voxel=x"}).find("expected a number"),
            std::string::npos);
  EXPECT_THROW(c.applyOverride("novalue"), ConfigError);
  EXPECT_THROW(c.applyOverride("odometry.voxel.sub=1"), ConfigError);
}

TEST(Config, TopLevelKeysAreChecked) {
  auto c = Config::fromText("odometry: {}\nodometyr: {}\n", "t.yaml");
  try {
    c.checkTopLevelKeys({"odometry"});
    FAIL() << "expected an error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown section 'odometyr'"), std::string::npos);
  }
}

TEST(Config, EffectiveValuesAreRecordedAndRoundTrip) {
  // Empty lists and empty sections too: MRPT writes both as a bare "key:", which it cannot read.
  auto c = Config::fromText("modules: []\nodometry:\n  voxel: 0.25\n  lever: [1, 2, 3]\ngravity: {}\n", "t");
  const auto s = c.section("odometry");
  Params::fromYaml(s);
  bool found = false;
  for (const auto& line : s.effective()) found |= line == "odometry.voxel = 0.25";
  EXPECT_TRUE(found);
  auto again = Config::fromText(c.toYaml(), "again");
  EXPECT_DOUBLE_EQ(Params::fromYaml(again.section("odometry")).voxel, 0.25);
  EXPECT_DOUBLE_EQ(Params::fromYaml(again.section("odometry")).lever[2], 3);
  EXPECT_TRUE(again.root()["modules"].isSequence()) << c.toYaml();
  EXPECT_TRUE(again.has("gravity")) << c.toYaml();
  EXPECT_NO_THROW(again.section("gravity").checkNoUnknownKeys());
}

TEST(Config, MissingFileAndBadYamlAreClear) {
  try {
    Config::fromFile("/nonexistent/x.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.yaml"), std::string::npos);
  }
  EXPECT_THROW(Config::fromText("- a\n- b\n", "list.yaml"), ConfigError);
}
